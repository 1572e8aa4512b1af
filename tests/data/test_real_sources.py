"""Non-sim data through every stage: a LeRobot dataset with joints only (franka_ros names, in the
driver's order), an MCAP log with no EE field (franka_ros names, the gripper on a topic of its own,
16UC1 millimetre depth) and an RGB-only dataset with calibration files (test_lerobot_rgb_only.py).

Each reaches raw -> aligned -> cache -> loader -> a training step -> LeRobot export -> reopened by
``LeRobotDataset``, and its FK TCP equals the sim store's, computed from the same joints.
"""

import numpy as np
import pytest

from dexbev.config import replace_sections
from dexbev.data.ingest import ingest
from dexbev.data.sources.mcap_writer import write_episode_mcap, written_source
from dexbev.data.store import DatasetInfo, StoreWriter
from dexbev.robots import load_robot
from tests.helpers import FRANKA_NAMES, lab_lerobot_source, through_every_stage, write_lab_lerobot

#: franka_ros publishes the fingers among the arm joints in this order (not the model's).
DRIVER_ORDER = ["panda_finger_joint1", *[f"panda_joint{i}" for i in (3, 1, 2, 4, 5, 6, 7)], "panda_finger_joint2"]


def _check_against_sim(stages, sim_aligned, store_tcp_atol=1e-6):
    aligned = stages["aligned"]
    assert aligned.info.has_tcp_pose and "tcp_pose_bev" in aligned.info.schema().names
    assert len(aligned) == len(sim_aligned)
    for i in range(len(aligned)):
        a, b = aligned.read(i), sim_aligned.read(i)
        assert a.n_frames == b.n_frames
        np.testing.assert_allclose(a.tcp_pose, b.tcp_pose, atol=store_tcp_atol)
    assert stages["cache"]["samples"] == sum(aligned.read(i).n_frames for i in range(len(aligned)))
    assert np.isfinite(stages["train"]["final_loss"])
    exported = stages["export"]
    assert exported.num_frames == aligned.info.n_frames
    first = aligned.read(0)
    from dexbev.layout import pack_state

    state, _ = pack_state(first.tcp_pose[..., :3], first.tcp_pose[..., 3:], first.gripper)
    np.testing.assert_allclose(np.asarray(exported[3]["observation.state"]), state[3], atol=1e-5)


def test_lerobot_joints_only_with_driver_names(sim_storage, sim_cfg, tmp_path):
    _, out = sim_storage
    raw_sim = out["raw"]
    root = write_lab_lerobot(raw_sim, tmp_path / "lab", FRANKA_NAMES, DRIVER_ORDER)
    cfg = replace_sections(sim_cfg, name="lab_lerobot", source=lab_lerobot_source(root, raw_sim.info.cameras))
    raw = ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    assert not raw.info.has_tcp_pose  # no EE field of its own: the TCP comes from FK at alignment
    for i in range(len(raw)):
        a, b = raw.read(i), raw_sim.read(i)
        np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=1e-7)
        np.testing.assert_allclose(a.gripper, b.gripper, atol=1e-6)
    stages = through_every_stage(cfg, raw, tmp_path)
    _check_against_sim(stages, out["aligned"])


def test_mcap_without_ee_field_with_driver_names_and_a_gripper_topic(sim_storage, sim_cfg, tmp_path):
    _, out = sim_storage
    raw_sim = out["raw"]
    robot = load_robot("panda")
    files = [
        write_episode_mcap(
            raw_sim.read(i),
            tmp_path / "logs" / f"ep{i}.mcap",
            robot,
            joint_names=FRANKA_NAMES,
            gripper_topic="/franka_gripper/joint_states",
            depth_encoding="16UC1",
        )
        for i in range(len(raw_sim))
    ]
    source = {
        **written_source(files, raw_sim.info.cameras),
        "joint_map": {k: v for k, v in FRANKA_NAMES.items() if k.startswith("robot0_")},
        "gripper": {
            "topic": "/franka_gripper/joint_states",
            "joint": "panda_finger_joint1",
            "open": 0.04,
            "closed": 0.0,
        },
    }
    cfg = replace_sections(
        sim_cfg, name="lab_mcap", source=source, cameras={c: {"depth_scale": 0.001} for c in raw_sim.info.cameras}
    )
    raw = ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    assert not raw.info.has_tcp_pose
    for i in range(len(raw)):
        a, b = raw.read(i), raw_sim.read(i)
        np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=1e-12)
        np.testing.assert_allclose(a.gripper, b.gripper, atol=1e-9)
        for cam in a.cameras:
            valid = np.isfinite(b.cameras[cam].depth) & (b.cameras[cam].depth < 60.0)
            np.testing.assert_allclose(a.cameras[cam].depth[valid], b.cameras[cam].depth[valid], atol=5e-4 + 1e-6)
    stages = through_every_stage(cfg, raw, tmp_path)
    # Millimetre depth moves ICP's registration by a fraction of a millimetre; the TCP does not depend on it.
    _check_against_sim(stages, out["aligned"])


def test_an_episode_field_the_schema_lacks_is_an_error(tmp_path):
    n = 3
    from tests.data.test_bad_input import _episode

    ep = _episode(n)
    info = DatasetInfo(
        name="x",
        stage="raw",
        robot="panda",
        arms=["right"],
        fps=10.0,
        cameras={"front": {"height": 8, "width": 8, "depth": True}},
        source={},
        config_hash="h",
        has_tcp_pose=False,
        has_base=True,
    )
    writer = StoreWriter(tmp_path / "raw", info)
    with pytest.raises(ValueError, match=r"episode 3: the raw store's schema has no column for \['tcp_pose_base'\]"):
        writer.write(ep)
    ep.tcp_pose = None
    ep.joint_positions = np.zeros((n, 7))
    with pytest.raises(ValueError, match=r"no column for \['joint_positions'\]"):
        writer.write(ep)


def test_two_publishers_on_joint_states_are_merged_by_name(sim_storage, sim_cfg, tmp_path):
    """An arm driver at the frame rate and a gripper driver at 3x that rate, offset 10 ms, both on `/joint_states`
    (each message naming only its own joints; the gripper's comes first in the file). Merged by name: the arm
    joints are the arm publisher's own samples, the gripper its publisher's samples interpolated to the frames."""
    from dexbev.data.sources.mcap import McapSource

    _, out = sim_storage
    raw_sim, robot = out["raw"], load_robot("panda")
    arm_names = {k: v for k, v in FRANKA_NAMES.items() if k.startswith("robot0_")}
    files = [
        write_episode_mcap(
            raw_sim.read(i),
            tmp_path / "logs" / f"ep{i}.mcap",
            robot,
            joint_names=FRANKA_NAMES,
            gripper_topic="/joint_states",
            gripper_rate=3,
            gripper_phase_s=0.01,
        )
        for i in range(len(raw_sim))
    ]
    source = {
        "type": "mcap",
        "files": [str(f) for f in files],
        "base_frame": "base_link",
        "tolerance_s": 0.01,
        "topics": {"joint_states": "/joint_states"},
        "joint_map": arm_names,
        "gripper": {"joint": "panda_finger_joint1", "open": 0.04, "closed": 0.0},
        "cameras": {
            c: {"image": f"/{c}/color", "depth": f"/{c}/depth", "camera_info": f"/{c}/camera_info"}
            for c in raw_sim.info.cameras
        },
    }
    cfg = replace_sections(sim_cfg, name="lab_two_publishers", source=source)
    raw = ingest(cfg, tmp_path / "raw", tmp_path / "work", progress=False)
    for i in range(len(raw)):
        a, b = raw.read(i), raw_sim.read(i)
        assert a.n_frames == b.n_frames and a.meta["sync"]["frames_dropped"] == 0
        np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=1e-12)
        # The logged gripper trajectory, rebuilt from the writer's rule: 3 samples per frame from 10 ms after it.
        dt = float(np.median(np.diff(b.timestamps)))
        t_log = (b.timestamps[:, None] + 0.01 + np.arange(3) * dt / 3).ravel()
        finger = 0.04 * (1.0 - np.clip(np.interp(t_log, b.timestamps, b.gripper[:, 0]), 0, 1))
        expected = 1.0 - np.interp(b.timestamps, t_log, finger) / 0.04
        # 1e-6: stamps near the epoch's 1.7e9 s keep about 0.2 us in float64 seconds.
        np.testing.assert_allclose(a.gripper[:, 0], expected, atol=1e-6)
        np.testing.assert_allclose(a.gripper[:, 0], b.gripper[:, 0], atol=0.05)  # and close to the true state
    publishers = McapSource(cfg.source, robot).read(0).meta["sync"]["joint_publishers"]
    assert publishers == [list(arm_names.values()), ["panda_finger_joint1"]]
