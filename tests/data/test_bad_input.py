"""Bad input gets a clear error naming the file, episode and frame, and nothing already written is damaged."""

import shutil

import numpy as np
import pytest

from dexbev.config import replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.ingest import ingest
from dexbev.data.sources.lerobot import LeRobotSource
from dexbev.data.store import EpisodeStore, read_parquet
from dexbev.paths import DatasetPaths
from dexbev.robots import load_robot
from tests.helpers import camera_fields


def _episode(n=4, h=8, w=8, depth=1.0):
    K = np.array([[10.0, 0, 3.5], [0, 10.0, 3.5], [0, 0, 1]])
    cam = CameraFrames(
        np.zeros((n, h, w, 3), np.uint8),
        np.full((n, h, w), depth, np.float32),
        np.broadcast_to(K, (n, 3, 3)).copy(),
        np.broadcast_to(np.eye(4), (n, 4, 4)).copy(),
    )
    pose = np.tile([0.1, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], (n, 1, 1))
    return Episode(
        index=3,
        timestamps=np.arange(n) * 0.05,
        tasks=["t"] * n,
        gripper=np.zeros((n, 1)),
        cameras={"front": cam},
        tcp_pose=pose,
        T_ref_base=np.broadcast_to(np.eye(4), (n, 4, 4)).copy(),
    )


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
    with pytest.raises(
        ValueError, match=r"camera 'front': depth has shape \(6, 8\) per frame but the image is \(8, 8\)"
    ):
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

    return OmegaConf.create(
        {
            "type": "lerobot",
            "root": str(root),
            "fields": {
                "joint_positions": "observation.state",
                "tcp_pose": None,
                "T_world_base": "observation.T_world_base",
                "action": None,
            },
            "gripper": {"feature": "observation.gripper"},
            "cameras": camera_fields(cameras),
        }
    )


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


@pytest.mark.parametrize("value", [np.nan, 0.0, -1.0])
def test_a_camera_without_any_valid_depth_is_an_error(value):
    ep = _episode(depth=value)
    with pytest.raises(
        ValueError, match=r"camera 'front': no valid depth in any frame \(every value is NaN, zero or negative\)"
    ):
        ep.validate("data.parquet")


def test_frames_without_depth_and_negative_depth_are_recorded_and_masked():
    from dexbev.data.ingest import _mask_invalid_depth

    ep = _episode(n=6)
    ep.cameras["front"].depth[2] = np.nan
    ep.cameras["front"].depth[4, :2] = -0.5
    ep.cameras["front"].depth[5, 0, 0] = 8.1e19  # a flipped exponent bit
    warnings = _mask_invalid_depth(ep, "log.mcap")
    assert any("1 of 6 frames have no valid depth (first: frame 2)" in w for w in warnings)
    assert any("16 negative depth values" in w for w in warnings)
    assert any("1 depth values over 1000 m (max 8.1e+19 m, first in frame 5)" in w for w in warnings)
    d = ep.cameras["front"].depth
    assert np.isnan(d[4, :2]).all() and np.isnan(d[5, 0, 0]) and np.nanmax(d) == 1.0
    ep.validate("log.mcap")  # usable: the rest of the depth is fine


def test_millimetre_depth_in_a_late_frame_is_found():
    ep = _episode(n=20)
    ep.cameras["front"].depth[13] = 850.0  # one frame the old 8-frame sample skipped
    with pytest.raises(ValueError, match=r"camera 'front' frame 13: median depth 850 m .*millimetres"):
        ep.validate("data.parquet")


@pytest.mark.parametrize(
    "what, change, match",
    [
        (
            "camera",
            lambda ep: ep.cameras["front"].T_ref_cam[:, 0, 3].__setitem__(slice(None), 1e6),
            r"frame 0: camera 'front' position 1e\+06 m exceeds 100 m",
        ),
        (
            "joints",
            lambda ep: (
                setattr(ep, "joint_positions", np.full((4, 7), 0.1)) or ep.joint_positions.__setitem__((2, 3), 1e4)
            ),
            r"frame 2: joint position 10000 rad \(or m\) exceeds 100",
        ),
        (
            "tcp",
            lambda ep: ep.tcp_pose[:, 0, 2].__setitem__(slice(None), 250.0),
            r"frame 0: tcp_pose position 250 m exceeds 100 m",
        ),
        (
            "base",
            lambda ep: ep.T_ref_base[:, 1, 3].__setitem__(slice(None), -3e3),
            r"frame 0: base position 3000 m exceeds 100 m",
        ),
    ],
)
def test_absurd_magnitudes_are_errors(what, change, match):
    ep = _episode()
    change(ep)
    with pytest.raises(ValueError, match=match):
        ep.validate("data.parquet")


def test_fk_and_ee_field_disagreement_fails_behind_an_option(sim_storage, sim_cfg, tmp_path):
    from dexbev.align.stage import align

    _, out = sim_storage
    strict = replace_sections(
        sim_cfg, alignment={**dict(sim_cfg.alignment), "tcp": {"compare_dataset_ee": True, "max_offset_m": 1e-5}}
    )
    with pytest.raises(
        ValueError,
        match=r"episode 0: FK and the dataset's EE field disagree by up to 0.\d+ mm .* over "
        r"alignment.tcp.max_offset_m = 0.01 mm",
    ):
        align(strict, out["raw"], tmp_path / "aligned", progress=False)


@pytest.mark.parametrize(
    "damage, match",
    [
        ("data", r"data/chunk-000/file-000.parquet: missing; meta/episodes says episode 0 is stored there"),
        ("episodes", r"no episode metadata \(meta/episodes/\*/\*.parquet\); the dataset was not finalised"),
        ("tasks", r"meta/tasks.parquet is missing"),
        ("info", r"not a LeRobot dataset folder \(no meta/info.json\)"),
    ],
)
def test_missing_lerobot_files_are_named_before_lerobot_looks_online(sim_storage, tmp_path, damage, match):
    root = _copy_source(sim_storage, tmp_path)
    victims = {
        "data": root / "data" / "chunk-000" / "file-000.parquet",
        "episodes": root / "meta" / "episodes",
        "tasks": root / "meta" / "tasks.parquet",
        "info": root / "meta" / "info.json",
    }
    victim = victims[damage]
    shutil.rmtree(victim) if victim.is_dir() else victim.unlink()
    with pytest.raises((ValueError, FileNotFoundError), match=match):
        LeRobotSource(_lerobot_mapping(root), load_robot("panda"))


def test_an_unfinalised_lerobot_dataset_is_named(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {"observation.state": {"dtype": "float32", "shape": (7,), "names": None}}
    ds = LeRobotDataset.create("lab/unfinished", fps=10, features=features, root=tmp_path / "ds", use_videos=False)
    for _ in range(3):
        ds.add_frame({"observation.state": np.zeros(7, np.float32), "task": "x"})
    ds.save_episode()  # the writer crashed before finalize()
    with pytest.raises(FileNotFoundError, match=r"ds: no episode metadata .* not finalised .*finalize\(\)"):
        LeRobotSource(_lerobot_mapping(tmp_path / "ds"), load_robot("panda"))


def test_a_bit_flipped_mcap_chunk_never_reaches_the_store(sim_storage, sim_cfg, tmp_path):
    from dexbev.data.sources.mcap_writer import write_episode_mcap, written_source

    _, out = sim_storage
    raw_sim = out["raw"]
    ep = raw_sim.read(0)
    log = write_episode_mcap(ep, tmp_path / "ep.mcap", load_robot("panda"), compression="none", chunk_size=256 * 1024)
    data = bytearray(log.read_bytes())
    k = ep.n_frames // 2
    needle = np.ascontiguousarray(ep.cameras["agentview"].depth[k], np.float32).tobytes()[:4096]
    at = data.find(needle)
    assert at > 0
    data[at + 4 * 100 + 3] ^= 0x60  # the exponent of one float: ~1 m becomes ~8e19 m
    log.write_bytes(bytes(data))
    source = written_source([log], raw_sim.info.cameras)
    cfg = replace_sections(sim_cfg, name="flipped", source=source)
    with pytest.warns(UserWarning, match=r"corrupt log; .*CRC"):
        store = ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    got = store.read(0)
    assert 2 <= got.n_frames < ep.n_frames  # the prefix before the corrupt chunk
    assert all(np.nanmax(c.depth) < 1000 for c in got.cameras.values())
    assert any("corrupt (CRC mismatch)" in w for w in store.info.provenance["warnings"])


def _lab_dataset(sim_storage, tmp_path, **write):
    from tests.data.test_real_sources import DRIVER_ORDER
    from tests.helpers import FRANKA_NAMES, lab_lerobot_source, write_lab_lerobot

    raw_sim = sim_storage[1]["raw"]
    root = write_lab_lerobot(raw_sim, tmp_path / "lab", FRANKA_NAMES, DRIVER_ORDER, **write)
    return lab_lerobot_source(root, raw_sim.info.cameras)


def test_a_nan_k_in_one_frame_is_named_through_the_pipeline(sim_storage, sim_cfg, tmp_path):
    """The K is there, so the error is not "no K in the data": it names episode 0, frame 6 and the camera."""

    def nan_k(episode, t, frame):
        if episode == 0 and t == 6:
            frame["observation.camera.agentview.K"] = np.full((3, 3), np.nan)

    source = _lab_dataset(sim_storage, tmp_path, edit=nan_k)
    cfg = replace_sections(sim_cfg, name="lab_nan_k", source=source)
    with pytest.raises(
        ValueError, match=r"lab episode 0 frame 6 camera 'agentview': K is not finite \(1 of \d+ frames"
    ):
        ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    assert not (tmp_path / "raw").exists()


@pytest.mark.parametrize("dtype", ["uint16", "int32"])
def test_integer_depth_without_a_scale_names_its_own_type(sim_storage, sim_cfg, tmp_path, dtype):
    """lerobot hands integer columns back as int64; the message names the dataset's declared type."""
    source = _lab_dataset(sim_storage, tmp_path, depth_dtype=dtype)
    cfg = replace_sections(sim_cfg, name="lab_int_depth", source=source)
    with pytest.raises(ValueError, match=rf"episode 0 camera 'agentview': depth is {dtype}; set cameras.agentview"):
        ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    millimetres = replace_sections(cfg, cameras={c: {"depth_scale": 0.001} for c in source["cameras"]})
    raw = ingest(millimetres, tmp_path / "raw", tmp_path / "work", progress=False)
    want = sim_storage[1]["raw"].read(0).cameras["agentview"].depth
    got = raw.read(0).cameras["agentview"].depth
    valid = np.isfinite(want) & (want < 60.0)
    np.testing.assert_allclose(got[valid], want[valid], atol=5e-4 + 1e-6)


def test_a_timestamp_is_printed_as_a_number():
    ep = _episode()
    ep.timestamps[2] = np.nan
    with pytest.raises(ValueError, match=r"episode 3 frame 2: timestamp nan is not finite"):
        ep.validate("data.parquet")
    ep.timestamps[2] = ep.timestamps[1]
    with pytest.raises(ValueError, match=r"\(0.05 s follows 0.05 s at frame 1\)"):
        ep.validate("data.parquet")
