"""Bad input gets a clear error naming the file, episode and frame, and nothing already written is damaged."""

import shutil

import numpy as np
import pytest

from dexbev.config import load_dataset_config, replace_sections
from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.ingest import ingest
from dexbev.data.pipeline import DatasetPaths
from dexbev.data.sources.lerobot import LeRobotSource
from dexbev.data.store import EpisodeStore, read_parquet
from dexbev.robots import load_robot


def _episode(n=4, h=8, w=8, depth=1.0):
    K = np.array([[10.0, 0, 3.5], [0, 10.0, 3.5], [0, 0, 1]])
    cam = CameraFrames(np.zeros((n, h, w, 3), np.uint8), np.full((n, h, w), depth, np.float32),
                       np.broadcast_to(K, (n, 3, 3)).copy(), np.broadcast_to(np.eye(4), (n, 4, 4)).copy())
    pose = np.tile([0.1, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], (n, 1, 1))
    return Episode(index=3, timestamps=np.arange(n) * 0.05, tasks=["t"] * n, gripper=np.zeros((n, 1)),
                   cameras={"front": cam}, tcp_pose=pose, T_ref_base=np.broadcast_to(np.eye(4), (n, 4, 4)).copy())


def test_a_good_episode_validates():
    _episode().validate("data.parquet")


def test_non_monotonic_timestamps_name_the_episode_and_frame():
    ep = _episode()
    ep.timestamps[2] = ep.timestamps[1]
    with pytest.raises(ValueError, match=r"data.parquet episode 3 frame 2: timestamps are not monotonic"):
        ep.validate("data.parquet")


def test_non_unit_quaternion_names_the_frame_and_arm():
    ep = _episode()
    ep.tcp_pose[1, 0, 3:] = [0.0, 0.0, 0.0, 1.2]
    with pytest.raises(ValueError, match=r"episode 3 frame 1 arm 0 tcp_pose quaternion.*norm 1.2"):
        ep.validate("data.parquet")


def test_depth_in_millimetres_labelled_as_metres_is_detected():
    ep = _episode(depth=850.0)
    with pytest.raises(ValueError, match=r"camera 'front' frame 0: median depth 850 m .*millimetres.*depth_scale"):
        ep.validate("data.parquet")


def test_mismatched_image_and_depth_sizes():
    ep = _episode()
    ep.cameras["front"].depth = np.ones((4, 6, 8), np.float32)
    with pytest.raises(ValueError, match=r"camera 'front': depth has shape \(6, 8\) per frame but the image is \(8, 8\)"):
        ep.validate("data.parquet")


def test_non_rigid_extrinsics_name_the_frame():
    ep = _episode()
    ep.cameras["front"].T_ref_cam[2, :3, :3] *= 1.1
    with pytest.raises(ValueError, match=r"episode 3 frame 2 camera 'front' extrinsics.*not orthonormal"):
        ep.validate("data.parquet")


@pytest.mark.parametrize("name", ["../etc", "a/b", "a..b", "bad|name"])
def test_dataset_names_that_would_escape_the_storage_root(name, tmp_path):
    with pytest.raises(ValueError, match="invalid dataset name"):
        load_dataset_config(name)
    with pytest.raises(ValueError, match="invalid dataset name"):
        DatasetPaths(tmp_path, name)


def _copy_source(sim_storage, tmp_path):
    storage, _ = sim_storage
    src = storage / "work" / "sources" / "dexbev" / "sim_lift_panda"
    dst = tmp_path / "lerobot"
    shutil.copytree(src, dst)
    return dst


def _lerobot_mapping(root, cameras=("agentview",)):
    from omegaconf import OmegaConf

    return OmegaConf.create({
        "type": "lerobot", "root": str(root),
        "fields": {"joint_positions": "observation.state", "gripper": "observation.gripper", "tcp_pose": None,
                   "T_world_base": "observation.T_world_base", "action": None},
        "cameras": {c: {"rgb": f"observation.images.{c}", "depth": f"observation.depth.{c}",
                        "K": f"observation.camera.{c}.K", "T_world_cam": f"observation.camera.{c}.T_world_cam"} for c in cameras},
    })


@pytest.mark.parametrize("damage", ["corrupt", "empty"])
def test_corrupt_or_empty_parquet_names_the_file(sim_storage, tmp_path, damage):
    root = _copy_source(sim_storage, tmp_path)
    victim = root / "data" / "chunk-000" / "file-000.parquet"
    victim.write_bytes(b"PAR1 this is not parquet" if damage == "corrupt" else b"")
    match = "not a readable Parquet file" if damage == "corrupt" else "file is empty"
    with pytest.raises(ValueError, match=rf"file-000.parquet: {match}"):
        LeRobotSource(_lerobot_mapping(root), load_robot("panda"))
    with pytest.raises(ValueError, match=match):
        read_parquet(victim)


def test_missing_camera_is_named_with_what_exists(sim_storage, tmp_path):
    root = _copy_source(sim_storage, tmp_path)
    with pytest.raises(ValueError, match=r"observation.images.frontview.*not in meta/info.json"):
        LeRobotSource(_lerobot_mapping(root, cameras=("frontview",)), load_robot("panda"))


def test_a_failed_rerun_leaves_the_committed_store_intact(sim_storage, sim_cfg, tmp_path):
    root = _copy_source(sim_storage, tmp_path)
    cfg = replace_sections(sim_cfg, source=dict(_lerobot_mapping(root, cameras=("agentview", "robot0_eye_in_hand"))))
    target = tmp_path / "raw"
    good = ingest(cfg, target, tmp_path / "work", progress=False)
    manifest = (target / "dataset.json").read_text()
    # The same dataset with its depth mislabelled (x 1000): episode 0 fails validation.
    bad = replace_sections(cfg, cameras={"agentview": {"depth_scale": 1000.0}})
    with pytest.raises(ValueError, match=r"episode 0 camera 'agentview' frame 0: median depth .* millimetres"):
        ingest(bad, target, tmp_path / "work", progress=False)
    assert (target / "dataset.json").read_text() == manifest
    again = EpisodeStore(target)
    assert again.info.config_hash == good.info.config_hash and len(again) == len(good)
    np.testing.assert_array_equal(again.read(1).cameras["agentview"].depth, good.read(1).cameras["agentview"].depth)
