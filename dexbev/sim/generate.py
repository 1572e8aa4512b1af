"""Generate scripted-expert demonstrations as a LeRobot v3.0 dataset.

    python -m dexbev.sim.generate task=lift robot=ur5e condition=camera+layout n_episodes=20 seed=0

Each frame holds, for every camera (third-person and wrist): RGB (PNG, lossless), metric depth
(float32 metres, lossless), ``K`` and ``T_world_cam`` (float64); the joint positions, per-arm
gripper state and TCP pose (position + ``[x, y, z, w]`` quaternion in the robot base frame),
``T_world_base``, the action (OSC deltas), the instruction as the frame's task, and a success flag.
``meta/dexbev_episodes.jsonl`` records, per episode, its seed, the sampled perturbation, the
operator speed factor and the outcome, and ``meta/dexbev_generate.json`` the generator's config,
so the dataset alone carries everything later stages need (a replay rebuilds each scene).

The dataset is written under a temporary folder and renamed into place when finalised, so an
interrupted run never leaves a half-written dataset under the final name. Each simulated episode is also kept
beside it (``.<name>.episodes/``, until the dataset is in place), so rerunning after a crash simulates only the
seeds not yet done and writes the dataset again from the kept ones; a changed generator config starts over.

Frames are drawn with the renderer's lighter meshes (``render_meshes: light``, ``dexbev.sim.render_mesh``) and
written a whole episode at a time by ``dexbev.sim.lerobot_writer`` (``writer: lerobot`` uses lerobot's
``add_frame``/``save_episode``, which read back the same values; docs/performance.md compares the two).

``workers`` > 1 runs episodes in that many processes (rendering dominates the cost): seeds go out in
rounds of ``workers``, and episodes are written in seed order, so the dataset is the one a single
process writes.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from dexbev.config import load_config  # noqa: E402
from dexbev.geometry.se3 import transform_to_pose  # noqa: E402
from dexbev.io import KeptResults  # noqa: E402
from dexbev.names import check_name  # noqa: E402
from dexbev.progress import progress_bar  # noqa: E402
from dexbev.protocol import check_condition  # noqa: E402
from dexbev.sim.benchmark import BenchmarkEnv  # noqa: E402
from dexbev.sim.experts import ScriptedExpert  # noqa: E402
from dexbev.sim.generator_identity import generator_identity  # noqa: E402
from dexbev.sim.lerobot_writer import open_writer  # noqa: E402
from dexbev.sim.render_mesh import render_meshes_named  # noqa: E402


def camera_key(camera: str) -> str:
    return camera.replace(".", "_")


def dataset_features(env: BenchmarkEnv) -> dict:
    h, w = env.image_size
    n_arms = len(env.robot.arms)
    features = {
        "observation.state": {
            "dtype": "float32",
            "shape": (len(env.robot.joint_names),),
            "names": env.robot.joint_names,
        },
        "observation.gripper": {"dtype": "float32", "shape": (n_arms,), "names": env.robot.arm_names},
        "observation.tcp_pose": {
            "dtype": "float64",
            "shape": (n_arms, 7),
            "names": {"arms": env.robot.arm_names, "pose": ["x", "y", "z", "qx", "qy", "qz", "qw"]},
        },
        "observation.T_world_base": {"dtype": "float64", "shape": (4, 4), "names": None},
        "action": {"dtype": "float32", "shape": (env.env.action_dim,), "names": None},
        # The simulator's object poses (world frame): the privileged-state policy's input, never the vision policies'.
        "observation.object_pose": {
            "dtype": "float64",
            "shape": (len(env.spec.objects), 7),
            "names": {"objects": list(env.spec.objects), "pose": ["x", "y", "z", "qx", "qy", "qz", "qw"]},
        },
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }
    for cam in env.cameras:
        key = camera_key(cam)
        features[f"observation.images.{key}"] = {
            "dtype": "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
        features[f"observation.depth.{key}"] = {"dtype": "float32", "shape": (h, w), "names": ["height", "width"]}
        features[f"observation.camera.{key}.K"] = {"dtype": "float64", "shape": (3, 3), "names": None}
        features[f"observation.camera.{key}.T_world_cam"] = {"dtype": "float64", "shape": (4, 4), "names": None}
    return features


def frame_from(env: BenchmarkEnv, obs: dict, action: np.ndarray, success: bool) -> dict:
    tcp = np.stack([np.concatenate(transform_to_pose(obs["T_base_tcp"][arm])) for arm in env.robot.arms])
    frame = {
        "observation.state": obs["joint_positions"].astype(np.float32),
        "observation.gripper": np.array([obs["gripper"][a] for a in env.robot.arms], np.float32),
        "observation.tcp_pose": tcp,
        "observation.T_world_base": obs["T_world_base"],
        "observation.object_pose": np.stack(
            [np.concatenate(transform_to_pose(obs["object_poses"][o])) for o in env.spec.objects]
        ),
        "action": np.asarray(action, np.float32),
        "next.success": np.array([success]),
        "task": obs["instruction"],
    }
    for cam in env.cameras:
        key = camera_key(cam)
        frame[f"observation.images.{key}"] = obs["images"][cam]
        frame[f"observation.depth.{key}"] = obs["depth"][cam]
        frame[f"observation.camera.{key}.K"] = obs["K"][cam]
        frame[f"observation.camera.{key}.T_world_cam"] = obs["T_world_cam"][cam]
    return frame


def run_episode(env: BenchmarkEnv, expert: ScriptedExpert, seed: int, condition: str) -> dict:
    """One scripted episode from ``seed``: its frames, outcome, speed factor and perturbation."""
    obs = env.reset(seed, condition)
    expert.reset(seed)
    frames, success = [], False
    while env.steps < env.spec.horizon and not success:
        action = expert.act(obs)[0]
        next_obs, success = env.step(action)
        frames.append(frame_from(env, obs, action, success))
        obs = next_obs
    return {
        "frames": frames,
        "success": bool(success),
        "steps": env.steps,
        "speed_factor": expert.speed,
        "perturbation": env.perturbation.to_dict(),
    }


_WORKER: dict = {}


def _worker_init(task: str, robot: str, image_size, render_meshes):
    os.environ.setdefault("MUJOCO_GL", "egl")
    env = BenchmarkEnv(task, robot, image_size=image_size, render_meshes=render_meshes)
    _WORKER.update(env=env, expert=ScriptedExpert(task, env.arm_order))


def _worker_episode(seed: int, condition: str) -> dict:
    return run_episode(_WORKER["env"], _WORKER["expert"], seed, condition)


def _dataset_root(cfg: DictConfig) -> tuple[str, Path]:
    """The dataset's repo id and folder."""
    check_condition(cfg.condition)
    repo_id = cfg.repo_id or f"dexbev/{cfg.task}_{cfg.robot.name}_{cfg.condition.replace('+', '_')}"
    for part in repo_id.split("/"):
        check_name(part, "dataset")
    return repo_id, Path(cfg.out_dir) / repo_id


def _finished(cfg: DictConfig, root: Path) -> FinishedEpisodes:
    return FinishedEpisodes(root.with_name(f".{root.name}.episodes"), cfg)


# Generation in shards (the raw stage's steps, dexbev.data.ingest.generation_shards): each shard simulates a range of
# the first pass's seeds into the folder of simulated episodes; `generate` then writes the dataset from them in seed
# order (simulating the few seeds that replace failed attempts), so the dataset is the one a single process writes.


def first_pass_seeds(cfg: DictConfig) -> list[int]:
    """The first ``n_episodes`` seeds not simulated yet (those every run needs; a failed attempt adds the next).
    Opens, or clears when another config left it, the folder the shards put their episodes in."""
    _, root = _dataset_root(cfg)
    finished = _finished(cfg, root)
    return [s for s in range(cfg.seed, cfg.seed + cfg.n_episodes) if not finished.has(s)]


def simulate(cfg: DictConfig, seeds: list[int], progress: bool = True) -> int:
    """Simulate the expert from each of ``seeds`` not simulated yet and keep the episodes for ``generate``; returns
    how many were simulated."""
    repo_id, root = _dataset_root(cfg)
    finished = _finished(cfg, root)
    todo = [s for s in seeds if not finished.has(s)]
    if not todo:
        return 0
    image_size = tuple(cfg.image_size) if cfg.image_size else None
    meshes = render_meshes_named(cfg.get("render_meshes", "light"), "conf/generate.yaml: render_meshes")
    with BenchmarkEnv(cfg.task, cfg.robot.name, image_size=image_size, render_meshes=meshes) as env:
        expert = ScriptedExpert(cfg.task, env.arm_order)
        for seed in progress_bar(
            todo, desc=f"{repo_id} seeds {todo[0]}-{todo[-1]}", unit="episode", disable=not progress
        ):
            finished.put(seed, run_episode(env, expert, seed, cfg.condition))
    return len(todo)


def generate(cfg: DictConfig) -> Path:
    """Write the dataset for a composed ``conf/generate.yaml``; returns its root folder."""
    repo_id, root = _dataset_root(cfg)
    robot = cfg.robot.name
    if root.exists() and not cfg.overwrite:
        raise FileExistsError(f"{root} exists; pass overwrite=true to regenerate it")
    tmp = root.with_name(f".{root.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)

    image_size = tuple(cfg.image_size) if cfg.image_size else None
    meshes = render_meshes_named(cfg.get("render_meshes", "light"), "conf/generate.yaml: render_meshes")
    with BenchmarkEnv(cfg.task, robot, image_size=image_size, render_meshes=meshes) as env, warnings.catch_warnings():
        # lerobot histograms the boolean success flag as uint8, and says so at every episode.
        warnings.filterwarnings("ignore", message="Converting input from bool to", category=RuntimeWarning)
        writer = open_writer(
            cfg.get("writer", "dexbev"), repo_id, tmp, int(env.spec.control_freq), dataset_features(env), robot
        )
        finished = _finished(cfg, root)
        episodes = _record(cfg, env, writer, repo_id, image_size, finished)
        writer.finalize()
    root = _commit(cfg, repo_id, tmp, root, episodes)
    finished.remove()
    return root


class FinishedEpisodes(KeptResults):
    """The simulated episodes of one generator config, one file per seed, kept until the dataset is in place:
    a rerun after a crash reads them instead of simulating again. A folder left by another config is cleared."""

    def __init__(self, folder: Path, cfg: DictConfig):
        self.keep_failed = bool(cfg.keep_failed)
        super().__init__(folder, generator_identity(cfg), what="episode")

    def get(self, seed: int) -> dict | None:
        return super().get(f"seed-{seed:07d}")

    def has(self, seed: int) -> bool:
        return self.path(f"seed-{seed:07d}").exists()

    def put(self, seed: int, result: dict) -> None:
        if not (result["success"] or self.keep_failed):
            result = {**result, "frames": []}  # a dropped attempt needs only its outcome
        super().put(f"seed-{seed:07d}", result)


def _record(
    cfg: DictConfig, env: BenchmarkEnv, writer, repo_id: str, image_size, finished: FinishedEpisodes
) -> list[dict]:
    """Run expert episodes (``workers`` at a time) until ``n_episodes`` are kept, reading those ``finished``
    holds; each kept one is saved by ``writer``. Returns one record per attempt."""
    episodes = []
    workers = max(1, int(cfg.get("workers", 1) or 1))
    expert = ScriptedExpert(cfg.task, env.arm_order)
    seeds = list(range(cfg.seed, cfg.seed + cfg.n_episodes * cfg.max_attempts_per_episode))
    bar = progress_bar(total=cfg.n_episodes, desc=f"{repo_id}", unit="episode")
    if len(finished):
        bar.write(f"{repo_id}: reading {len(finished)} episodes an interrupted run simulated ({finished.folder})")
    pool = None
    if workers > 1:
        pool = ProcessPoolExecutor(
            workers,
            mp_context=mp.get_context("spawn"),
            initializer=_worker_init,
            initargs=(cfg.task, cfg.robot.name, image_size, env.render_meshes),
        )
    try:
        while seeds and len([e for e in episodes if e["kept"]]) < cfg.n_episodes:
            round_seeds, seeds = seeds[:workers], seeds[workers:]
            results = [finished.get(s) for s in round_seeds]
            missing = [s for s, r in zip(round_seeds, results) if r is None]
            if pool is None:
                simulated = [run_episode(env, expert, s, cfg.condition) for s in missing]
            else:
                simulated = list(pool.map(_worker_episode, missing, [cfg.condition] * len(missing)))
            for seed, result in zip(missing, simulated):
                finished.put(seed, result)
            simulated = iter(simulated)
            results = [r if r is not None else next(simulated) for r in results]
            for seed, result in zip(round_seeds, results):
                if len([e for e in episodes if e["kept"]]) >= cfg.n_episodes:
                    break
                kept = result["success"] or bool(cfg.keep_failed)
                episode_index = writer.save_episode(result["frames"]) if kept else None
                bar.update(int(kept))
                episodes.append(
                    {
                        "episode_index": episode_index,
                        "seed": seed,
                        "kept": kept,
                        **{k: result[k] for k in ("success", "steps", "speed_factor", "perturbation")},
                    }
                )
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    bar.close()
    return episodes


def _commit(cfg: DictConfig, repo_id: str, tmp: Path, root: Path, episodes: list[dict]) -> Path:
    """Check enough episodes were kept, write the attempt log and the config beside the dataset, and move it
    into place."""
    images = tmp / "images"  # lerobot's staging folder for PNGs; empty once they are in the parquet files
    if images.exists() and not any(p.is_file() for p in images.rglob("*")):
        shutil.rmtree(images)
    kept = [e for e in episodes if e["kept"]]
    if len(kept) < cfg.n_episodes:
        raise RuntimeError(
            f"{repo_id}: only {len(kept)} of {cfg.n_episodes} episodes succeeded in {len(episodes)} attempts"
        )
    with open(tmp / "meta" / "dexbev_episodes.jsonl", "w") as f:
        for e in episodes:
            f.write(json.dumps(e) + "\n")
    (tmp / "meta" / "dexbev_generate.json").write_text(
        json.dumps(OmegaConf.to_container(cfg, resolve=True), indent=2) + "\n"
    )
    if root.exists():
        shutil.rmtree(root)
    os.replace(tmp, root)
    return root


def main(argv=None) -> int:
    cfg = load_config("generate", sys.argv[1:] if argv is None else argv)
    root = generate(cfg)
    print(f"wrote {root}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
