"""Export aligned stores back out to LeRobot v3.0, keeping what LeRobot conversions usually drop.

The exported dataset has, per frame: ``observation.state`` (the 20-D BEV-frame proprioception,
``dexbev.layout``), ``observation.arm_mask``, ``action`` (the next aligned frame's 20-D pose, so the
action is an absolute BEV-frame target), ``action.source`` (the source's own action, when it had
one), ``observation.tau`` (normalised time), and per camera the image, the metric depth, ``K`` and
``T_bev_cam``. ``meta/dexbev_alignment.json`` carries the calibration provenance, the BEV frame
(designation, RoI, grid, ``T_world_bev`` per episode) and the alignment record of every episode.
Several stores (datasets, robots, tasks) go into one dataset when their frames have the same fields; their
instructions are its LeRobot tasks and ``observation.environment_state`` is the task's one-hot vector.

    python -m dexbev.data.export outputs/store/aligned/sim_lift_panda outputs/store/export/sim_lift_panda
    python -m dexbev.data.export <store> [<store> ...] <out> [--cameras a,b] [--image-size 96x96] [--no-depth]
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from dexbev.data.cache import view_sample
from dexbev.data.store import EpisodeStore
from dexbev.layout import STATE_NAMES, pack_state
from dexbev.names import check_name
from dexbev.progress import progress_bar
from dexbev.sim.lerobot_writer import LeRobotWriter


def _check_stores(stores: list[EpisodeStore]) -> None:
    """Several stores go into one dataset only when a frame of each has the same fields."""
    first = stores[0].info
    for store in stores:
        info = store.info
        if info.stage != "aligned":
            raise ValueError(f"{store.root}: only aligned stores are exported (this one is {info.stage!r})")
        for field, mine, theirs in [
            ("fps", info.fps, first.fps),
            ("action_dim", info.action_dim, first.action_dim),
            ("cameras", _camera_shapes(info), _camera_shapes(first)),
        ]:
            if mine != theirs:
                raise ValueError(
                    f"{store.root}: {field} {mine!r} differs from {stores[0].root}'s {theirs!r}; "
                    "only stores with the same frame fields are exported into one dataset"
                )


def _camera_shapes(info) -> dict:
    return {cam: (spec["height"], spec["width"], bool(spec["depth"])) for cam, spec in info.cameras.items()}


def export_features(
    stores: list[EpisodeStore],
    cameras: list[str],
    image_size: tuple[int, int] | None,
    depth: bool,
    tasks: list[str],
    action: str = "pose",
) -> dict:
    if action not in ("pose", "source"):
        raise ValueError(f"action must be 'pose' (the next frame's 20-D pose) or 'source', not {action!r}")
    info = stores[0].info
    source = {"dtype": "float32", "shape": (info.action_dim,), "names": None}
    features = {
        "observation.state": {"dtype": "float32", "shape": (20,), "names": STATE_NAMES},
        "observation.arm_mask": {"dtype": "bool", "shape": (2,), "names": None},
        "observation.tau": {"dtype": "float32", "shape": (1,), "names": None},
        "action": {"dtype": "float32", "shape": (20,), "names": STATE_NAMES},
    }
    if len(tasks) > 1:  # LeRobot's policies read no instruction: the task one-hot is their environment state
        features["observation.environment_state"] = {"dtype": "float32", "shape": (len(tasks),), "names": tasks}
    if info.joint_names and all(s.info.joint_names == info.joint_names for s in stores):
        features["observation.joint_positions"] = {
            "dtype": "float32",
            "shape": (len(info.joint_names),),
            "names": info.joint_names,
        }
    if action == "source":  # the source's own action is the dataset's ``action``; the pose target stays beside it
        if not info.action_dim:
            raise ValueError(f"{stores[0].root}: no source actions recorded, so action='source' cannot be exported")
        features["action.pose"], features["action"] = features["action"], source
    elif info.action_dim:
        features["action.source"] = source
    for cam in cameras:
        spec = info.cameras[cam]
        h, w = image_size or (spec["height"], spec["width"])
        features[f"observation.images.{cam}"] = {
            "dtype": "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
        if spec["depth"] and depth:
            features[f"observation.depth.{cam}"] = {"dtype": "float32", "shape": (h, w), "names": ["height", "width"]}
        features[f"observation.camera.{cam}.K"] = {"dtype": "float64", "shape": (3, 3), "names": None}
        features[f"observation.camera.{cam}.T_bev_cam"] = {"dtype": "float64", "shape": (4, 4), "names": None}
    return features


def export_lerobot(
    stores: EpisodeStore | list[EpisodeStore],
    out_root: str | Path,
    repo_id: str | None = None,
    cameras: list[str] | None = None,
    image_size: tuple[int, int] | None = None,
    depth: bool = True,
    action: str = "pose",
) -> Path:
    """Write aligned stores as one LeRobot v3.0 dataset at ``out_root`` (temp folder, then renamed).

    ``cameras`` picks the cameras (default: all), ``image_size`` (h, w) area-resizes their images (and scales
    ``K``), ``depth=False`` leaves the depth maps out. ``action="source"`` makes the source's own action
    (robosuite's OSC deltas for sim data) the dataset's ``action``, with the pose target as ``action.pose``.
    With several stores, every episode keeps its instruction as its LeRobot task, and
    ``observation.environment_state`` is the task's one-hot vector."""
    stores = [stores] if isinstance(stores, EpisodeStore) else list(stores)
    _check_stores(stores)
    info = stores[0].info
    cameras = list(info.cameras) if cameras is None else list(cameras)
    unknown = sorted(set(cameras) - set(info.cameras))
    if unknown:
        raise ValueError(f"{stores[0].root}: no camera {unknown}; it has {list(info.cameras)}")
    repo_id = repo_id or f"dexbev/{info.name}_aligned"
    for part in repo_id.split("/"):
        check_name(part, "repo id part")
    tasks = sorted({str(e["task"]) for store in stores for e in store.info.episodes})
    features = export_features(stores, cameras, image_size, depth, tasks, action)
    root = Path(out_root)
    tmp = root.with_name(f".{root.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    robot_type = info.robot if len({s.info.robot for s in stores}) == 1 else "mixed"
    writer = LeRobotWriter(repo_id, tmp, int(round(info.fps)), features, robot_type)
    episodes = []
    for store in stores:
        for ep in progress_bar(store, desc=f"export {store.info.name}", unit="episode", leave=False):
            writer.save_episode(list(_episode_frames(ep, features, cameras, image_size, tasks)))
            episodes.append({"dataset": store.info.name, "source_episode": ep.index, **ep.meta})
    writer.finalize()
    (tmp / "meta" / "dexbev_alignment.json").write_text(json.dumps(_alignment(stores, episodes), indent=2) + "\n")
    if root.exists():
        shutil.rmtree(root)
    os.replace(tmp, root)
    return root


def _episode_frames(ep, features: dict, cameras: list[str], image_size, tasks: list[str]):
    state, mask = pack_state(ep.tcp_pose[..., :3], ep.tcp_pose[..., 3:], ep.gripper)
    target = np.concatenate([state[1:], state[-1:]])  # the next frame's pose; the last frame holds
    for t in range(ep.n_frames):
        frame = {
            "observation.state": state[t].astype(np.float32),
            "observation.arm_mask": mask,
            "observation.tau": np.array([ep.tau[t]], np.float32),
            "task": ep.tasks[t],
        }
        if "action.pose" in features:
            frame["action"], frame["action.pose"] = ep.action[t].astype(np.float32), target[t].astype(np.float32)
        else:
            frame["action"] = target[t].astype(np.float32)
        if "observation.environment_state" in features:
            frame["observation.environment_state"] = np.eye(len(tasks), dtype=np.float32)[tasks.index(ep.tasks[t])]
        if "observation.joint_positions" in features:
            frame["observation.joint_positions"] = ep.joint_positions[t].astype(np.float32)
        if "action.source" in features:
            frame["action.source"] = ep.action[t].astype(np.float32)
        for cam in cameras:
            c = ep.cameras[cam]
            rgb, K = c.rgb[t], c.K[t]
            if image_size is not None:
                view = view_sample(rgb, None, K, c.T_ref_cam[t], tuple(image_size))
                rgb, K = view["rgb"], view["K"]
            frame[f"observation.images.{cam}"] = rgb
            if f"observation.depth.{cam}" in features:
                depth = c.depth[t]
                if image_size is not None:
                    depth = _resize_nearest(depth, image_size)
                frame[f"observation.depth.{cam}"] = depth
            frame[f"observation.camera.{cam}.K"] = K
            frame[f"observation.camera.{cam}.T_bev_cam"] = c.T_ref_cam[t]
        yield frame


def _resize_nearest(depth: np.ndarray, size) -> np.ndarray:
    import cv2

    return cv2.resize(depth, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)


def _alignment(stores: list[EpisodeStore], episodes: list[dict]) -> dict:
    """``meta/dexbev_alignment.json``: per source dataset, its frames, BEV frame, calibration and provenance."""

    def record(info) -> dict:
        return {
            "dataset": info.name,
            "robot": info.robot,
            "arms": info.arms,
            "config_hash": info.config_hash,
            "bev": info.bev,
            "calibration": {cam: spec["calibration"] for cam, spec in info.cameras.items()},
            "cameras": info.cameras,
            "depth_scale": info.depth_scale,
            "provenance": info.provenance,
            "source": info.source,
        }

    frames = {
        "poses": "bev",
        "cameras": "OpenCV (x right, y down, z forward), K with pixel centres at integers",
        "quaternions": "[x, y, z, w]",
        "state_layout": "per arm [x, y, z, r6d(6), gripper], 2 slots",
    }
    out = {"format": "dexbev-alignment/2", "frames": frames, **record(stores[0].info), "episodes": episodes}
    if len(stores) > 1:
        out["datasets"] = [record(s.info) for s in stores]
    return out


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m dexbev.data.export", description=__doc__.split("\n\n")[0])
    parser.add_argument("stores", nargs="+", help="aligned store folders, then the output folder")
    parser.add_argument("--cameras", default=None, help="comma-separated cameras to keep (default: all)")
    parser.add_argument("--image-size", default=None, help="HxW: area-resize the images (and scale K)")
    parser.add_argument("--no-depth", action="store_true", help="leave the depth maps out")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if len(args.stores) < 2:
        parser.error("give at least one aligned store and the output folder")
    *stores, out = args.stores
    size = tuple(int(v) for v in args.image_size.lower().split("x")) if args.image_size else None
    cameras = args.cameras.split(",") if args.cameras else None
    root = export_lerobot([EpisodeStore(s) for s in stores], out, None, cameras, size, not args.no_depth)
    print(f"wrote {root}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
