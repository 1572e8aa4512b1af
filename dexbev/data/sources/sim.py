"""Sim-born datasets: generated on demand by ``dexbev.sim.generate``, then read as LeRobot datasets.

    source:
      type: sim
      task: lift               # conf/benchmark/<task>.yaml
      condition: camera+layout
      n_episodes: 4
      seed: 0
      image_size: [128, 128]

The generated folder lives under the work directory and is reused while the generator config is
unchanged (``meta/dexbev_generate.json``); any change regenerates it. (A dataset with ``source.demos_of`` never
comes here: it reads that dataset's stores, ``dexbev.data.stages.stores_config``.)
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from dexbev.config import conf_dir, load_config
from dexbev.data.sources.lerobot import LeRobotSource
from dexbev.names import check_name
from dexbev.sim.generator_identity import generator_identity


def generator_config(source: DictConfig, robot: str, out_dir: Path, name: str) -> DictConfig:
    """The generator's config for this source. Only the robot (a config-group choice, a validated name) is a
    Hydra override; every other value, the output folder above all, is merged as a plain value, so nothing in
    it is parsed or interpolated (a `${...}` in a path stays text)."""

    cfg = _generate_defaults(check_name(robot, "robot"), *_stamps(robot))
    values = {
        "task": str(source.task),
        "condition": str(source.get("condition", "official")),
        "n_episodes": _count(source.get("n_episodes"), "source.n_episodes", name),
        "seed": int(source.get("seed", 0)),
        "out_dir": str(out_dir),
        "repo_id": f"dexbev/{check_name(name, 'dataset')}",
        "workers": int(source.get("workers", 1) or 1),
    }
    if source.get("image_size"):
        h, w = source.image_size
        values["image_size"] = [int(h), int(w)]
    merged = OmegaConf.merge(cfg, OmegaConf.create({k: _literal(v) for k, v in values.items()}))
    OmegaConf.set_readonly(merged, True)
    return merged


def _stamps(robot: str) -> tuple[int, int]:
    """When the generator's and the robot's config files last changed (a composition is reused until then)."""
    conf = conf_dir()
    return tuple(
        (conf / f).stat().st_mtime_ns if (conf / f).exists() else 0 for f in ("generate.yaml", f"robot/{robot}.yaml")
    )


@lru_cache(maxsize=32)
def _generate_defaults(robot: str, *_file_stamps: int) -> DictConfig:
    """``conf/generate.yaml`` composed for ``robot``: 0.1 s of Hydra that every fingerprint of a sim dataset
    would pay again (the graph's sensor takes them all on every tick); read-only, so callers merge onto it."""
    return load_config("generate", [f"robot={robot}"])


def _literal(value):
    """A value OmegaConf must not interpolate: a backslash escapes each ``${``."""
    return value.replace("${", "\\${") if isinstance(value, str) else value


def sim_dataset(source: DictConfig, robot: str, work_dir: Path, name: str) -> Path:
    """The generated LeRobot folder for this source config, generating it when missing or stale."""
    from dexbev.sim.generate import generate  # lazy: robosuite and lerobot, only when generating

    cfg = generator_config(source, robot, Path(work_dir), name)
    return _current(cfg, Path(work_dir), name) or generate(OmegaConf.merge(cfg, {"overwrite": True}))


def pending_seeds(source: DictConfig, robot: str, work_dir: Path, name: str) -> list[int]:
    """The seeds of the generator's first pass (one per episode asked for) not yet simulated; none when the generated
    folder is current. Opens the folder of simulated episodes the shards put theirs in (``simulate_seeds``)."""
    from dexbev.sim.generate import first_pass_seeds

    cfg = generator_config(source, robot, Path(work_dir), name)
    if _current(cfg, Path(work_dir), name):
        return []
    return first_pass_seeds(cfg)


def simulate_seeds(source: DictConfig, robot: str, work_dir: Path, name: str, seeds: list[int], progress: bool) -> int:
    """Simulate ``seeds`` into the folder of simulated episodes that ``sim_dataset`` then writes the dataset from."""
    from dexbev.sim.generate import simulate

    return simulate(generator_config(source, robot, Path(work_dir), name), seeds, progress)


def _current(cfg: DictConfig, work_dir: Path, name: str) -> Path | None:
    """The generated folder when it was written from this generator config."""
    root = Path(work_dir) / "dexbev" / name
    stamp = root / "meta" / "dexbev_generate.json"
    return root if stamp.exists() and _stamped_identity(stamp) == generator_identity(cfg) else None


def _stamped_identity(stamp: Path) -> dict | None:
    """The identity of the config a generated folder was written from (None where it cannot be read, or was
    written before the renderer's meshes were recorded)."""
    try:
        written = json.loads(stamp.read_text())
        return generator_identity(OmegaConf.create(written)) if "render_meshes" in written else None
    except (OSError, ValueError):
        return None


def generated_mapping(root: Path, robot, name: str) -> DictConfig:
    """The LeRobot-source mapping of a generated dataset's features (``dexbev.sim.generate``): every camera with its
    depth, ``K`` and ``T_world_cam``, the joints, TCP poses, base pose, actions and object poses."""
    info = json.loads((Path(root) / "meta" / "info.json").read_text())
    cameras = {}
    for key in info["features"]:
        if key.startswith("observation.images."):
            cam = key.removeprefix("observation.images.")
            cameras[cam] = {
                "rgb": key,
                "depth": f"observation.depth.{cam}",
                "K": f"observation.camera.{cam}.K",
                "T_world_cam": f"observation.camera.{cam}.T_world_cam",
            }
    return OmegaConf.create(
        {
            "type": "lerobot",
            "root": str(root),
            "repo_id": f"dexbev/{name}",
            "fields": {
                "joint_positions": "observation.state",
                "tcp_pose": "observation.tcp_pose",
                "T_world_base": "observation.T_world_base",
                "action": "action",
                "object_pose": "observation.object_pose" if "observation.object_pose" in info["features"] else None,
            },
            "gripper": {arm: {"feature": "observation.gripper", "index": i} for i, arm in enumerate(robot.arm_names)},
            "cameras": cameras,
        }
    )


def sim_source(source: DictConfig, robot, work_dir: Path, name: str) -> LeRobotSource:
    root = sim_dataset(source, robot.name, work_dir, name)
    mapping = generated_mapping(root, robot, name)
    episode_meta = {}
    for line in (root / "meta" / "dexbev_episodes.jsonl").read_text().splitlines():
        e = json.loads(line)
        if e["kept"]:
            episode_meta[int(e["episode_index"])] = {k: e[k] for k in ("seed", "speed_factor", "perturbation", "steps")}
    generated = OmegaConf.to_container(generator_config(source, robot.name, Path(work_dir), name), resolve=True)
    for meta in episode_meta.values():
        meta["sim"] = {
            "task": generated["task"],
            "condition": generated["condition"],
            "robot": robot.name,
            "image_size": generated["image_size"],
            "render_meshes": generated["render_meshes"],  # a replay draws what the generator drew
        }
    return LeRobotSource(mapping, robot, episode_meta)


def _count(value, key: str, dataset: str) -> int:
    """A positive whole number from a config value; anything else is an error naming the key."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        value = None
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not (number == number and number >= 1 and number == int(number)):
        raise ValueError(f"dataset '{dataset}': {key} must be a whole number >= 1, got {value!r}")
    return int(number)
