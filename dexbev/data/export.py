"""Export an aligned store back out to LeRobot v3.0, keeping what LeRobot conversions usually drop.

The exported dataset has, per frame: ``observation.state`` (the 20-D BEV-frame proprioception,
``dexbev.layout``), ``observation.arm_mask``, ``action`` (the next aligned frame's 20-D pose, so the
action is an absolute BEV-frame target), ``action.source`` (the source's own action, when it had
one), ``observation.tau`` (normalised time), and per camera the image, the metric depth, ``K`` and
``T_bev_cam``. ``meta/dexbev_alignment.json`` carries the calibration provenance, the BEV frame
(designation, RoI, grid, ``T_world_bev`` per episode) and the alignment record of every episode.

    python -m dexbev.data.export outputs/store/aligned/sim_lift_panda outputs/store/export/sim_lift_panda
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from dexbev.data.store import EpisodeStore
from dexbev.layout import STATE_NAMES, pack_state
from dexbev.names import check_name


def export_features(store: EpisodeStore) -> dict:
    info = store.info
    features = {
        "observation.state": {"dtype": "float32", "shape": (20,), "names": STATE_NAMES},
        "observation.arm_mask": {"dtype": "bool", "shape": (2,), "names": None},
        "observation.tau": {"dtype": "float32", "shape": (1,), "names": None},
        "action": {"dtype": "float32", "shape": (20,), "names": STATE_NAMES},
    }
    if info.joint_names:
        features["observation.joint_positions"] = {
            "dtype": "float32",
            "shape": (len(info.joint_names),),
            "names": info.joint_names,
        }
    if info.action_dim:
        features["action.source"] = {"dtype": "float32", "shape": (info.action_dim,), "names": None}
    for cam, spec in info.cameras.items():
        h, w = spec["height"], spec["width"]
        features[f"observation.images.{cam}"] = {
            "dtype": "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
        if spec["depth"]:
            features[f"observation.depth.{cam}"] = {"dtype": "float32", "shape": (h, w), "names": ["height", "width"]}
        features[f"observation.camera.{cam}.K"] = {"dtype": "float64", "shape": (3, 3), "names": None}
        features[f"observation.camera.{cam}.T_bev_cam"] = {"dtype": "float64", "shape": (4, 4), "names": None}
    return features


def export_lerobot(store: EpisodeStore, out_root: str | Path, repo_id: str | None = None) -> Path:
    """Write the aligned store as a LeRobot v3.0 dataset at ``out_root`` (temp folder, then renamed)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    info = store.info
    if info.stage != "aligned":
        raise ValueError(f"{store.root}: only aligned stores are exported (this one is {info.stage!r})")
    repo_id = repo_id or f"dexbev/{info.name}_aligned"
    for part in repo_id.split("/"):
        check_name(part, "repo id part")
    root = Path(out_root)
    tmp = root.with_name(f".{root.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    dataset = LeRobotDataset.create(
        repo_id,
        fps=int(round(info.fps)),
        features=export_features(store),
        root=tmp,
        robot_type=info.robot,
        use_videos=False,
    )
    episodes = []
    for ep in store:
        state, mask = pack_state(ep.tcp_pose[..., :3], ep.tcp_pose[..., 3:], ep.gripper)
        target = np.concatenate([state[1:], state[-1:]])  # the next frame's pose; the last frame holds
        for t in range(ep.n_frames):
            frame = {
                "observation.state": state[t].astype(np.float32),
                "observation.arm_mask": mask,
                "observation.tau": np.array([ep.tau[t]], np.float32),
                "action": target[t].astype(np.float32),
                "task": ep.tasks[t],
            }
            if info.joint_names:
                frame["observation.joint_positions"] = ep.joint_positions[t].astype(np.float32)
            if info.action_dim:
                frame["action.source"] = ep.action[t].astype(np.float32)
            for cam, c in ep.cameras.items():
                frame[f"observation.images.{cam}"] = c.rgb[t]
                if c.depth is not None:
                    frame[f"observation.depth.{cam}"] = c.depth[t]
                frame[f"observation.camera.{cam}.K"] = c.K[t]
                frame[f"observation.camera.{cam}.T_bev_cam"] = c.T_ref_cam[t]
            dataset.add_frame(frame)
        dataset.save_episode()
        episodes.append({"source_episode": ep.index, **ep.meta})
    dataset.finalize()
    images = tmp / "images"  # lerobot's PNG staging folder, empty once the frames are in parquet
    if images.exists() and not any(p.is_file() for p in images.rglob("*")):
        shutil.rmtree(images)
    alignment = {
        "format": "dexbev-alignment/1",
        "dataset": info.name,
        "robot": info.robot,
        "arms": info.arms,
        "config_hash": info.config_hash,
        "frames": {
            "poses": "bev",
            "cameras": "OpenCV (x right, y down, z forward), K with pixel centres at integers",
            "quaternions": "[x, y, z, w]",
            "state_layout": "per arm [x, y, z, r6d(6), gripper], 2 slots",
        },
        "bev": info.bev,
        "calibration": {cam: spec["calibration"] for cam, spec in info.cameras.items()},
        "cameras": info.cameras,
        "depth_scale": info.depth_scale,
        "provenance": info.provenance,
        "source": info.source,
        "episodes": episodes,
    }
    (tmp / "meta" / "dexbev_alignment.json").write_text(json.dumps(alignment, indent=2) + "\n")
    if root.exists():
        shutil.rmtree(root)
    os.replace(tmp, root)
    return root


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m dexbev.data.export <aligned store> <output folder>", file=sys.stderr)
        return 2
    print(f"wrote {export_lerobot(EpisodeStore(argv[0]), argv[1])}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
