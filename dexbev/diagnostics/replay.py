"""Diagnostic ladder, step 1: a demo's own cached action chunks, replayed open-loop through the evaluation controller.

    python -m dexbev.diagnostics.replay sim_lift_panda [--storage outputs/store] [--episodes 20] \\
        [--rate 0.1] [--replan 8]

Each demo is reset to its own seed and perturbation; at every replanning step the chunk of the
cached sample nearest in normalised time to how far the replay has progressed is handed to the
``ChunkController`` (the same tracker the policy's chunks go through). No learning is involved, so a
failure here is in the action interface: frames, 6D rotations, the gripper mapping, the time spacing
of chunk steps or the controller gains. The replay must succeed on at least 95% of the demos.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dexbev.data.cache import load_cache_index
from dexbev.data.checks import load_dataset_config
from dexbev.data.stages import dataset_paths
from dexbev.data.store import EpisodeStore
from dexbev.paths import default_storage
from dexbev.policies.control import ChunkController, ChunkTracker
from dexbev.sim.benchmark import BenchmarkEnv, rollout
from dexbev.sim.render_mesh import recorded_render_meshes


class DemoChunks:
    """A demo's cached chunks as a chunk source: the sample nearest to the replay's progress in normalised time."""

    needs_images = False  # the chunks come from the cache: no camera is rendered

    def __init__(self, shard: Path, tracker: ChunkTracker):
        self.tau = np.load(shard / "tau.npy")
        self.actions = np.load(shard / "actions.npy").astype(np.float64)
        self.tracker = tracker
        self.progress = 0.0
        self._started = False

    def __call__(self, obs: dict, T_world_bev: np.ndarray) -> np.ndarray:
        if self._started:
            self.progress += self.tracker.consumed
        self._started = True
        i = int(np.clip(np.searchsorted(self.tau, self.tau[0] + self.progress + 1e-9) - 1, 0, len(self.tau) - 1))
        return self.actions[i]


def replay_episode(
    env, aligned_meta: dict, shard: Path, robot_name: str, spacing: float, rate: float, replan_steps: int
) -> dict:

    T_world_bev = np.asarray(aligned_meta["T_world_bev"], np.float64)
    tracker = ChunkTracker(chunk_spacing=spacing, rate=rate)
    source = DemoChunks(shard, tracker)
    controller = ChunkController(env.robot, env.arm_order, lambda obs: T_world_bev, tracker, replan_steps, plan=source)
    sim = aligned_meta["sim"]
    result = rollout(controller, sim["task"], robot_name, sim["condition"], int(aligned_meta["seed"]), env=env)
    return {
        "seed": int(aligned_meta["seed"]),
        "condition": sim["condition"],
        "success": bool(result.success),
        "steps": int(result.steps),
        "demo_steps": int(aligned_meta.get("steps", 0)),
        "seconds": result.seconds,
    }


def replay_demos(
    aligned_root: str | Path,
    cache_root: str | Path,
    episodes: int | None = None,
    rate: float = 0.1,
    replan_steps: int = 8,
    progress: bool = True,
) -> list[dict]:
    """Replay up to ``episodes`` demos of a sim-born dataset; one row per demo."""
    from dexbev.progress import progress_bar

    aligned = EpisodeStore(aligned_root)
    index = load_cache_index(cache_root)
    shards = {s["episode_index"]: Path(cache_root) / s["dir"] for s in index["shards"]}
    entries = aligned.info.episodes[: episodes or None]
    if not entries or "sim" not in entries[0]["meta"]:
        raise ValueError(
            f"{aligned_root}: only sim-born datasets (with a seed and perturbation per episode) can be replayed"
        )
    sim = entries[0]["meta"]["sim"]
    rows = []
    with BenchmarkEnv(
        sim["task"], sim["robot"], image_size=tuple(sim["image_size"]), render_meshes=recorded_render_meshes(sim)
    ) as env:
        for entry in progress_bar(entries, desc=f"replay {aligned.info.name}", unit="demo", disable=not progress):
            row = replay_episode(
                env,
                entry["meta"],
                shards[entry["index"]],
                sim["robot"],
                float(index["chunk"]["spacing_s"]),
                rate,
                replan_steps,
            )
            rows.append({"episode": entry["index"], **row})
    return rows


def main(argv=None) -> int:

    parser = argparse.ArgumentParser(
        description="Replay a sim dataset's own cached chunks through the evaluation controller."
    )
    parser.add_argument("dataset")
    parser.add_argument("--storage", type=Path, default=None)
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--rate", type=float, default=0.1, help="normalised seconds of chunk per control step")
    parser.add_argument("--replan", type=int, default=8, help="control steps between chunks")
    args = parser.parse_args(argv)
    paths = dataset_paths(args.storage or default_storage(), load_dataset_config(args.dataset))
    rows = replay_demos(paths.aligned, paths.cache, args.episodes, args.rate, args.replan)
    for row in rows:
        print(json.dumps(row))
    wins = sum(r["success"] for r in rows)
    print(
        f"{args.dataset}: {wins}/{len(rows)} demos replayed to success ({100.0 * wins / len(rows):.0f}%), "
        f"rate {args.rate} s/step, replan every {args.replan} steps"
    )
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
