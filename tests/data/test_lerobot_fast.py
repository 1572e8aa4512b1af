"""The Arrow reader of LeRobot episodes returns what lerobot's own `LeRobotDataset.__getitem__` returns, frame for
frame: the sim's generated dataset, and a lab-style dataset written by lerobot (driver joint names, uint16 depth)."""

import numpy as np
import pytest
from omegaconf import OmegaConf

from dexbev.data.sources.lerobot import LeRobotSource
from dexbev.data.sources.lerobot_frames import ArrowFrames, ItemFrames
from dexbev.robots import load_robot
from tests.data.test_bad_input import _copy_source, _lerobot_mapping


def _episodes(mapping: dict, reader: str):
    source = LeRobotSource(OmegaConf.create({**mapping, "reader": reader}), load_robot("panda"))
    return source, [source.read(i) for i in source.episode_indices()]


def _assert_same(a, b):
    assert a.tasks == b.tasks and a.n_frames == b.n_frames
    for field in ("timestamps", "gripper", "joint_positions", "tcp_pose", "T_ref_base", "action", "object_pose"):
        x, y = getattr(a, field), getattr(b, field)
        assert (x is None) == (y is None), field
        if x is not None:
            assert x.dtype == y.dtype, field
            np.testing.assert_array_equal(x, y, err_msg=field)
    assert a.cameras.keys() == b.cameras.keys()
    for cam in a.cameras:
        for field in ("rgb", "depth", "K", "T_ref_cam"):
            x, y = getattr(a.cameras[cam], field), getattr(b.cameras[cam], field)
            assert x.dtype == y.dtype and x.shape == y.shape, (cam, field)
            np.testing.assert_array_equal(x, y, err_msg=f"{cam} {field}")


def test_the_sim_dataset_reads_the_same_both_ways(sim_storage, tmp_path):
    root = _copy_source(sim_storage, tmp_path)
    mapping = dict(_lerobot_mapping(root, cameras=("agentview", "robot0_eye_in_hand")))
    mapping["fields"] = {
        **mapping["fields"],
        "tcp_pose": "observation.tcp_pose",
        "action": "action",
        "object_pose": "observation.object_pose",
    }
    fast_source, fast = _episodes(mapping, "arrow")
    _, slow = _episodes(mapping, "lerobot")
    start, stop = fast_source._ranges[0]
    assert isinstance(fast_source_frames := _frames(fast_source, start, stop), ArrowFrames), fast_source_frames
    for a, b in zip(fast, slow, strict=True):
        _assert_same(a, b)


def _frames(source, start, stop):
    from dexbev.data.sources.lerobot_frames import episode_frames

    return episode_frames(source.dataset, start, stop, ["observation.images.agentview"])


@pytest.mark.parametrize("depth_dtype", ["float32", "uint16"])
def test_a_lab_dataset_reads_the_same_both_ways(sim_storage, tmp_path, depth_dtype):
    from tests.data.test_real_sources import DRIVER_ORDER
    from tests.helpers import FRANKA_NAMES, lab_lerobot_source, write_lab_lerobot

    raw_sim = sim_storage[1]["raw"]
    root = write_lab_lerobot(raw_sim, tmp_path / "lab", FRANKA_NAMES, DRIVER_ORDER, depth_dtype=depth_dtype)
    mapping = lab_lerobot_source(root, raw_sim.info.cameras)
    _, fast = _episodes(mapping, "arrow")
    _, slow = _episodes(mapping, "lerobot")
    for a, b in zip(fast, slow, strict=True):
        _assert_same(a, b)
    assert fast[0].cameras["agentview"].depth.dtype == np.dtype(depth_dtype)


def test_an_unknown_reader_is_named():
    from dexbev.data.sources.lerobot_frames import episode_frames

    with pytest.raises(ValueError, match=r"source.reader must be one of \('arrow', 'lerobot'\), got 'fast'"):
        episode_frames(None, 0, 1, [], "fast")
    assert ItemFrames  # the fallback stays importable for video datasets
