"""MCAP logs written by the mcap library (ROS 2 CDR + a JSON channel), ingested back."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from dexbev.config import replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.ingest import ingest
from dexbev.data.sources.mcap import McapSource
from dexbev.data.sources.mcap_log import TruncatedLogWarning
from dexbev.data.sources.mcap_writer import write_episode_mcap, written_source
from dexbev.robots import load_robot


def _mcap_source(files, cameras, tolerance=0.01):
    return written_source(files, cameras, tolerance_s=tolerance)


@pytest.fixture(scope="module")
def logs(sim_storage, tmp_path_factory):
    """Two episodes of the sim raw store, written as MCAP logs with cameras stamped 4 ms late."""
    _, out = sim_storage
    raw = out["raw"]
    robot = load_robot("panda")
    folder = tmp_path_factory.mktemp("mcap")
    files = [
        write_episode_mcap(
            raw.read(i), folder / f"episode_{i}.mcap", robot, camera_offset_s=0.004, chunk_size=64 * 1024
        )
        for i in range(len(raw))
    ]
    return raw, files


def test_mcap_log_is_ingested_like_its_source(logs, tmp_path, sim_cfg):
    raw, files = logs
    cfg = replace_sections(sim_cfg, source=_mcap_source(files, raw.info.cameras))
    store = ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    assert len(store) == len(raw)
    for i in range(len(raw)):
        a, b = raw.read(i), store.read(i)
        assert b.n_frames == a.n_frames and b.tasks == a.tasks
        np.testing.assert_allclose(b.timestamps, a.timestamps - a.timestamps[0], atol=1e-6)
        np.testing.assert_allclose(b.joint_positions, a.joint_positions, atol=1e-12)
        np.testing.assert_allclose(b.gripper, a.gripper, atol=1e-9)
        np.testing.assert_allclose(b.T_ref_base, a.T_ref_base, atol=1e-6)
        for cam in a.cameras:
            assert np.array_equal(b.cameras[cam].rgb, a.cameras[cam].rgb)
            assert np.array_equal(b.cameras[cam].depth, a.cameras[cam].depth)
            np.testing.assert_allclose(b.cameras[cam].K, a.cameras[cam].K, atol=1e-9)
            np.testing.assert_allclose(b.cameras[cam].T_ref_cam, a.cameras[cam].T_ref_cam, atol=1e-6)
    assert store.info.cameras["agentview"]["calibration"]["format"] == "ros_camera_info_msg"


def test_truncated_log_yields_its_readable_prefix(logs, tmp_path):
    raw, files = logs
    data = Path(files[0]).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    cfg = OmegaConf.create(_mcap_source([cut], raw.info.cameras))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ep = McapSource(cfg, load_robot("panda")).read(0)
    messages = [str(w.message) for w in caught if issubclass(w.category, TruncatedLogWarning)]
    assert messages and str(cut) in messages[0] and "lost" in messages[0]
    full = raw.read(0)
    assert 2 <= ep.n_frames < full.n_frames
    np.testing.assert_array_equal(ep.joint_positions, full.joint_positions[: ep.n_frames])
    assert np.array_equal(ep.cameras["agentview"].rgb, full.cameras["agentview"].rgb[: ep.n_frames])
    assert ep.meta["truncated"]["bytes_read"] < len(data)


def test_unreadable_log_is_a_clear_error(logs, tmp_path):
    raw, files = logs
    head = tmp_path / "head.mcap"
    head.write_bytes(Path(files[0]).read_bytes()[:40])  # magic and part of the header: no messages
    with pytest.raises(ValueError, match="head.mcap: no readable messages"):
        McapSource(OmegaConf.create(_mcap_source([head], raw.info.cameras)), load_robot("panda"))
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty.mcap: file is empty"):
        McapSource(OmegaConf.create(_mcap_source([empty], raw.info.cameras)), load_robot("panda"))


def test_streams_outside_the_tolerance_are_not_synchronised(logs):
    raw, files = logs
    with pytest.raises(ValueError, match="every stream within 0.002 s"):
        McapSource(OmegaConf.create(_mcap_source(files[:1], raw.info.cameras, tolerance=0.002)), load_robot("panda"))


def test_missing_camera_topic_is_named(logs):
    raw, files = logs
    cfg = _mcap_source(files[:1], raw.info.cameras)
    cfg["cameras"]["agentview"]["image"] = "/front/color"
    with pytest.raises(ValueError, match="no messages on topic /front/color"):
        McapSource(OmegaConf.create(cfg), load_robot("panda"))


def test_dataset_config_for_mcap_composes():
    cfg = load_dataset_config("sim_lift_panda", ["source.type=mcap"])
    assert cfg.source.type == "mcap"


def test_nearest_pairs_each_query_with_the_closest_message():
    from dexbev.data.sources.mcap_log import nearest

    idx, dt = nearest(np.array([2.0, 0.0, 1.0]), np.array([0.4, 0.6, 5.0, -1.0, 1.0]))
    assert idx.tolist() == [1, 2, 0, 1, 2]
    np.testing.assert_allclose(dt, [0.4, 0.4, 3.0, 1.0, 0.0])
    idx, dt = nearest(np.array([]), np.array([1.0]))
    assert np.isinf(dt).all()
