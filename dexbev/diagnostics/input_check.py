"""Diagnostic ladder, step 3: do the policy's inputs at evaluation match the ones it trained on?

    python -m dexbev.diagnostics.input_check sim_lift_panda_100 [--storage outputs/result] [--episodes 5] \\
        [--checkpoint ckpt.pt]

Each demo of a sim-born dataset is reset to its own seed and perturbation, and the inputs the
evaluation builds live from the simulator (``PolicyChunks.observation``: the BEV image and vertex map,
each camera's image and vertex map, the proprioception) are compared with the cache's first sample
of that demo, which went through ingestion, alignment and the cache build. With a checkpoint, the
policy's chunk from either input is compared with the demo's own chunk, so a model that fits its
training samples but not the live ones shows up as a train/evaluation mismatch rather than as
undertraining.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from dexbev.data.cache import load_cache_index
from dexbev.data.checks import load_dataset_config
from dexbev.data.loader import BevCacheDataset
from dexbev.data.stages import dataset_paths
from dexbev.data.store import EpisodeStore
from dexbev.paths import default_storage
from dexbev.policies.flow.cache_inputs import policy_config, training_fields
from dexbev.policies.flow.checkpoint import load_policy
from dexbev.policies.flow.modeling import FlowPolicy
from dexbev.policies.flow.observation import PolicyChunks
from dexbev.sim.benchmark import BenchmarkEnv
from dexbev.sim.render_mesh import recorded_render_meshes


def _difference(name: str, live: np.ndarray, cached: np.ndarray) -> dict:
    """How far a live input is from the cached one: NaN patterns, max and mean absolute difference."""
    live, cached = np.asarray(live, np.float64), np.asarray(cached, np.float64)
    if live.shape != cached.shape:
        return {"input": name, "shape_live": list(live.shape), "shape_cache": list(cached.shape)}
    both = np.isfinite(live) & np.isfinite(cached)
    diff = np.abs(live - cached)[both]
    return {
        "input": name,
        "nan_mismatch": float(np.mean(np.isfinite(live) != np.isfinite(cached))),
        "max_abs": float(diff.max()) if diff.size else 0.0,
        "mean_abs": float(diff.mean()) if diff.size else 0.0,
    }


def probe_model(index: dict):
    """An untrained token policy that reads every input the cache has (its weights are never used)."""
    from omegaconf import OmegaConf

    layers = ["observed", "robot"] if index["grid"].get("robot_layer") else []
    model = {"encoder": "dexbev", "bev_layers": layers}
    return FlowPolicy(policy_config(OmegaConf.create({"model": model}), [index])).eval()


def check_inputs(
    aligned_root: str | Path,
    cache_root: str | Path,
    episodes: int = 5,
    checkpoint: str | Path | None = None,
    progress: bool = True,
) -> list[dict]:
    """One row per demo and input: the live input against the cached one (and, with a checkpoint, the chunk errors)."""
    from dexbev.progress import progress_bar

    aligned = EpisodeStore(aligned_root)
    index = load_cache_index(cache_root)
    entries = aligned.info.episodes[:episodes]
    if not entries or "sim" not in entries[0]["meta"]:
        raise ValueError(
            f"{aligned_root}: only sim-born datasets (with a seed and perturbation per episode) can be checked"
        )
    if checkpoint:
        model, state = load_policy(checkpoint)
        tasks, grid = state["tasks"], state["grid"]
    else:
        model = probe_model(index)
        tasks, grid = list(model.cfg.tasks), index["grid"]
    fields, bev_vertex, embodiment = training_fields(model)
    objects = state.get("objects", []) if checkpoint else []
    dataset = BevCacheDataset(
        [cache_root], fields=fields, bev_vertex=bev_vertex, embodiment=embodiment, objects=objects or None
    )
    starts = np.concatenate([[0], np.cumsum([s["samples"] for s in index["shards"]])])
    first_sample = {s["episode_index"]: int(starts[i]) for i, s in enumerate(index["shards"])}
    sim = entries[0]["meta"]["sim"]
    rows = []
    with BenchmarkEnv(
        sim["task"], sim["robot"], image_size=tuple(sim["image_size"]), render_meshes=recorded_render_meshes(sim)
    ) as env:
        chunks = PolicyChunks(model, tasks, grid, env.robot, objects)
        for entry in progress_bar(entries, desc=f"inputs {aligned.info.name}", unit="demo", disable=not progress):
            meta = entry["meta"]
            T_world_bev = np.asarray(meta["T_world_bev"], np.float64)
            obs = env.reset(int(meta["seed"]), meta["sim"]["condition"], render=True)
            live = chunks.observation(obs, T_world_bev)
            cached = {k: v[None] for k, v in dataset[first_sample[entry["index"]]].items()}
            if "embodiment_id" in live:  # the checkpoint's robot ids, not this one cache's
                cached["embodiment_id"] = live["embodiment_id"]
            for key in sorted(set(live) & set(cached) - {"task_id", "embodiment_id"}):
                rows.append(
                    {
                        "episode": entry["index"],
                        "seed": int(meta["seed"]),
                        **_difference(key, live[key][0].numpy(), cached[key][0].numpy()),
                    }
                )
            if checkpoint:
                demo = cached["actions"][0].numpy()
                generator = torch.Generator()
                errors = {}
                for name, obs_in in (("cache", cached), ("live", {**cached, **live})):
                    generator.manual_seed(0)
                    chunk = model.sample({k: v for k, v in obs_in.items() if k != "actions"}, generator)[0].numpy()
                    errors[name] = float(np.linalg.norm(chunk[:, :3] - demo[:, :3], axis=-1).mean())
                rows.append(
                    {
                        "episode": entry["index"],
                        "seed": int(meta["seed"]),
                        "input": "chunk position error (m)",
                        "from_cache": errors["cache"],
                        "from_live": errors["live"],
                    }
                )
    return rows


def main(argv=None) -> int:

    parser = argparse.ArgumentParser(
        description="Compare the inputs built live at evaluation with the cached training inputs."
    )
    parser.add_argument("dataset")
    parser.add_argument("--storage", type=Path, default=None)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--checkpoint", type=Path, default=None)
    args = parser.parse_args(argv)
    paths = dataset_paths(args.storage or default_storage(), load_dataset_config(args.dataset))
    rows = check_inputs(paths.aligned, paths.cache, args.episodes, args.checkpoint)
    for row in rows:
        print(json.dumps(row))
    by_input: dict[str, list[dict]] = {}
    for row in rows:
        by_input.setdefault(row["input"], []).append(row)
    print(f"\n{args.dataset}: {args.episodes} demos, live inputs against the cache's first sample of each demo\n")
    print("| input | NaN pattern differs | max abs diff | mean abs diff |")
    print("|---|---:|---:|---:|")
    for name, group in by_input.items():
        if "from_cache" in group[0]:
            continue
        if "max_abs" not in group[0]:
            print(f"| `{name}` | shape {group[0]['shape_live']} live, {group[0]['shape_cache']} cached | | |")
            continue
        print(
            f"| `{name}` | {100 * max(r['nan_mismatch'] for r in group):.2f}% | "
            f"{max(r['max_abs'] for r in group):.4g} | "
            f"{np.mean([r['mean_abs'] for r in group]):.4g} |"
        )
    chunk_rows = [r for r in rows if "from_cache" in r]
    if chunk_rows:
        print(
            f"\nmean chunk position error against the demo's chunk: from cached inputs "
            f"{np.mean([r['from_cache'] for r in chunk_rows]):.4f} m, "
            f"from live inputs {np.mean([r['from_live'] for r in chunk_rows]):.4f} m"
        )
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
