"""An RGB-only LeRobot dataset laid out like LIBERO's (8-D state: EE position, axis-angle, 2 finger joints),
written by lerobot, with calibration files for a fixed camera and a wrist camera mounted on the TCP."""

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from dexbev.config import replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.ingest import ingest
from tests.helpers import through_every_stage

N, H, W = 6, 48, 64
K = [[50.0, 0.0, 31.5], [0.0, 50.0, 23.5], [0.0, 0.0, 1.0]]


def _state(t):
    pos = [0.45 + 0.01 * t, -0.02 * t, 0.30]
    rotvec = Rotation.from_euler("xyz", [np.pi, 0.0, 0.05 * t]).as_rotvec()
    return np.array([*pos, *rotvec, 0.04 - 0.005 * t, -(0.04 - 0.005 * t)], np.float32)


@pytest.fixture(scope="module")
def libero_like(tmp_path_factory):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("libero")
    features = {
        "observation.state": {"dtype": "float32", "shape": (8,), "names": None},
        "observation.images.image": {"dtype": "image", "shape": (H, W, 3), "names": ["height", "width", "channels"]},
        "observation.images.wrist_image": {
            "dtype": "image",
            "shape": (H, W, 3),
            "names": ["height", "width", "channels"],
        },
        "action": {"dtype": "float32", "shape": (7,), "names": None},
    }
    ds = LeRobotDataset.create("test/libero_like", fps=10, features=features, root=root / "ds", use_videos=False)
    rng = np.random.default_rng(0)
    for t in range(N):
        ds.add_frame(
            {
                "observation.state": _state(t),
                "action": np.zeros(7, np.float32),
                "task": "put the bowl on the plate",
                "observation.images.image": rng.integers(0, 255, (H, W, 3), dtype=np.uint8),
                "observation.images.wrist_image": rng.integers(0, 255, (H, W, 3), dtype=np.uint8),
            }
        )
    ds.save_episode()
    ds.finalize()
    T_world_front = np.eye(4)
    T_world_front[:3, :3] = Rotation.from_euler("xyz", [-2.4, 0.0, 1.57]).as_matrix()
    T_world_front[:3, 3] = [1.0, 0.0, 1.0]
    T_tcp_wrist = np.eye(4)
    T_tcp_wrist[:3, 3] = [0.0, 0.05, -0.03]
    (root / "front.yaml").write_text(
        yaml.safe_dump({"K": K, "T_world_cam": T_world_front.tolist(), "width": W, "height": H})
    )
    (root / "wrist.yaml").write_text(
        yaml.safe_dump({"K": K, "T_world_cam": T_tcp_wrist.tolist(), "width": W, "height": H})
    )
    base = load_dataset_config("sim_lift_panda")
    cfg = replace_sections(
        base,
        name="libero_like",
        source={
            "type": "lerobot",
            "root": str(root / "ds"),
            "gripper": {"feature": "observation.state", "index": 6, "open": 0.04, "closed": 0.0},
            "fields": {
                "joint_positions": None,
                "tcp_pose": "observation.state",
                "tcp_pose_slice": [0, 6],
                "tcp_pose_format": "xyz_axis_angle",
                "T_world_base": None,
                "action": "action",
            },
            "cameras": {
                "image": {"rgb": "observation.images.image"},
                "wrist_image": {"rgb": "observation.images.wrist_image"},
            },
        },
        cameras={
            "image": {"calibration": str(root / "front.yaml")},
            "wrist_image": {"calibration": str(root / "wrist.yaml"), "mount": "tcp"},
        },
        bev={**dict(base.bev), "frame": "robot_base", "roi": None},
    )
    raw = ingest(cfg, root / "raw", root / "work", progress=False)
    return cfg, raw, T_world_front, T_tcp_wrist, root


def test_state_slices_and_pose_format_are_decoded(libero_like):
    _, raw, _, _, _ = libero_like
    ep = raw.read(0)
    for t in range(N):
        s = _state(t).astype(np.float64)
        np.testing.assert_allclose(ep.tcp_pose[t, 0, :3], s[:3], atol=1e-6)
        R = Rotation.from_quat(ep.tcp_pose[t, 0, 3:]).as_matrix()
        np.testing.assert_allclose(R, Rotation.from_rotvec(s[3:6]).as_matrix(), atol=1e-6)
        assert ep.gripper[t, 0] == pytest.approx((s[6] - 0.04) / -0.04, abs=1e-6)


def test_calibration_files_and_the_wrist_mount(libero_like):
    _, raw, T_world_front, T_tcp_wrist, _ = libero_like
    ep = raw.read(0)
    np.testing.assert_allclose(ep.cameras["image"].T_ref_cam[3], T_world_front)
    for t in range(N):
        s = _state(t).astype(np.float64)
        T_world_tcp = np.eye(4)
        T_world_tcp[:3, :3] = Rotation.from_rotvec(s[3:6]).as_matrix()
        T_world_tcp[:3, 3] = s[:3]
        np.testing.assert_allclose(ep.cameras["wrist_image"].T_ref_cam[t], T_world_tcp @ T_tcp_wrist, atol=1e-6)
    assert raw.info.cameras["wrist_image"]["mount"] == "tcp:right"
    assert raw.info.cameras["image"]["calibration"]["format"] == "plain"


def test_rgb_only_views_carry_their_spectrum_inputs_through_every_stage(libero_like):
    cfg, raw, _, _, root = libero_like
    stages = through_every_stage(cfg, raw, root)
    aligned, ds = stages["aligned"], stages["dataset"]
    assert aligned.info.provenance["icp"] == {}  # no depth: nothing to register
    assert np.isfinite(stages["train"]["final_loss"]) and stages["export"].num_frames == N
    np.testing.assert_allclose(np.asarray(stages["export"][2]["observation.camera.image.K"]), K, atol=1e-5)
    sample = ds[2]
    assert "image.vertex" not in sample and "image.K" in sample
    np.testing.assert_allclose(
        sample["wrist_image.T_bev_cam"].numpy(), aligned.read(0).cameras["wrist_image"].T_ref_cam[2], atol=1e-6
    )
    scale = cfg.cache.view_size[1] / W
    assert float(sample["image.K"][0, 0]) == pytest.approx(50.0 * scale)
    assert bool(sample["bev_height"].isnan().all())  # no depth anywhere: an empty BEV image
