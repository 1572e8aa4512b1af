"""The simulated benchmark: perturbation protocol, reproducibility, observations and a short expert episode."""

import subprocess
import sys

import numpy as np
import pytest
from omegaconf import OmegaConf

from dexbev.geometry import aligned_vertex_map
from dexbev.geometry.camera import look_at
from dexbev.sim.benchmark import BenchmarkEnv, rollout
from dexbev.sim.experts import ScriptedExpert
from dexbev.sim.perturbation import (
    CameraMutation,
    mutated_camera_pose,
    points_in_roi,
    sample_camera_mutation,
    sample_rigid_mutation,
)

CAMERA = OmegaConf.create({"azimuth_deg": 140, "tilt_deg": 60, "roll_deg": 60, "distance_m": 1.0})
LAYOUT = OmegaConf.create({"translation_m": 0.10, "rotation_deg": 5.0})


def test_sampled_mutations_stay_in_the_protocol_ranges():
    rng = np.random.default_rng(0)
    cams = [sample_camera_mutation(rng, CAMERA) for _ in range(2000)]
    az = np.array([c.azimuth_deg for c in cams])
    assert az.min() >= -70 and az.max() <= 70 and az.max() - az.min() > 130  # uniform over 140 deg
    assert max(abs(c.tilt_deg) for c in cams) <= 30 and max(abs(c.roll_deg) for c in cams) <= 30
    assert max(abs(c.distance_delta_m) for c in cams) <= 0.5
    rigid = [sample_rigid_mutation(rng, LAYOUT) for _ in range(500)]
    assert np.abs([r.translation_m for r in rigid]).max() <= 0.10
    assert np.abs([r.rotation_deg for r in rigid]).max() <= 5.0


def test_camera_orbit_geometry():
    centre = np.array([0.0, 0.0, 0.8])
    T0 = look_at([1.0, 0.0, 1.8], centre)
    same = mutated_camera_pose(T0, centre, CameraMutation(0, 0, 0, 0), 0.5)
    np.testing.assert_allclose(same, T0, atol=1e-12)
    quarter = mutated_camera_pose(T0, centre, CameraMutation(90, 0, 0, 0.3), 0.5)
    np.testing.assert_allclose(quarter[:3, 3] - centre, [0, 1, 1] / np.sqrt(2) * (np.sqrt(2) + 0.3), atol=1e-9)
    rolled = mutated_camera_pose(T0, centre, CameraMutation(0, 0, 25, 0), 0.5)
    np.testing.assert_allclose(rolled[:3, 2], T0[:3, 2], atol=1e-12)  # roll keeps the optical axis
    assert np.degrees(np.arccos(rolled[:3, 0] @ T0[:3, 0])) == pytest.approx(25)


def test_points_in_roi():
    pts = np.array([[0, 0, 0.8], [0.31, 0, 0.8], [np.nan, 0, 0], [0.1, -0.1, 0.95]])
    assert points_in_roi(pts, [0, 0, 0.8], [0.6, 0.6, 0.3]) == 2


@pytest.fixture(scope="module")
def lift():
    with BenchmarkEnv("lift", "panda", image_size=(96, 96)) as env:
        yield env


def world_tcp(env, obs):
    return obs["T_world_base"] @ obs["T_base_tcp"]["right"]


def test_same_seed_same_episode(lift):
    a = lift.reset(11, "camera+layout")
    pa, cube_a = lift.perturbation.to_dict(), a["privileged"]["cube_pos"].copy()
    b = lift.reset(11, "camera+layout")
    assert lift.perturbation.to_dict() == pa
    np.testing.assert_array_equal(b["privileged"]["cube_pos"], cube_a)
    np.testing.assert_array_equal(b["joint_positions"], a["joint_positions"])
    np.testing.assert_array_equal(b["images"]["agentview"], a["images"]["agentview"])
    lift.reset(12, "camera+layout")
    assert lift.perturbation.to_dict() != pa


def test_layout_moves_base_and_scene_but_keeps_the_tcp_in_the_world(lift):
    official = lift.reset(5, "official")
    moved = lift.reset(5, "layout")
    p = lift.perturbation
    assert p.base is not None and p.scene is not None and p.camera is None
    # The base moved by the sampled translation; the arm was re-solved so the TCP stayed put.
    np.testing.assert_allclose(
        moved["T_world_base"][:3, 3] - official["T_world_base"][:3, 3], p.base.translation_m, atol=1e-6
    )
    np.testing.assert_allclose(world_tcp(lift, moved)[:3, 3], world_tcp(lift, official)[:3, 3], atol=1.5e-3)
    R_err = world_tcp(lift, moved)[:3, :3].T @ world_tcp(lift, official)[:3, :3]
    assert np.degrees(np.arccos(np.clip((np.trace(R_err) - 1) / 2, -1, 1))) < 1.0
    # The cube moved with the table (by the scene mutation), not with the robot.
    assert np.linalg.norm(moved["privileged"]["cube_pos"] - official["privileged"]["cube_pos"]) > 1e-3


def test_camera_condition_moves_the_camera_and_keeps_the_roi_in_view(lift):
    official = lift.reset(8, "official")
    mutated = lift.reset(8, "camera")
    p = lift.perturbation
    assert p.camera is not None and p.base is None
    T = mutated["T_world_cam"]["agentview"]
    np.testing.assert_allclose(T, np.array(p.extra["T_world_cam"]), atol=1e-6)
    assert np.linalg.norm(T[:3, 3] - official["T_world_cam"]["agentview"][:3, 3]) > 0.01
    points = aligned_vertex_map(mutated["depth"]["agentview"], mutated["K"]["agentview"], T)
    assert points_in_roi(points, lift.spec.roi.center, lift.spec.roi.size) >= 400 * (96 * 96) / (64 * 64) * 0.5


def _T_tcp_cam(obs, cam="robot0_eye_in_hand"):
    return np.linalg.inv(obs["T_world_base"] @ obs["T_base_tcp"]["right"]) @ obs["T_world_cam"][cam]


def test_mount_condition_moves_the_wrist_camera_on_its_hand_within_the_protocol(lift):
    from scipy.spatial.transform import Rotation

    official = lift.reset(9, "official")
    mounted = lift.reset(9, "mount")
    p = lift.perturbation
    assert p.camera is None and p.base is None and set(p.mounts) == {"robot0_eye_in_hand"}
    # The camera moved in the hand's frame by exactly the sampled motion, expressed in its own axes.
    delta = np.linalg.inv(_T_tcp_cam(official)) @ _T_tcp_cam(mounted)
    np.testing.assert_allclose(delta, p.mounts["robot0_eye_in_hand"].T, atol=1e-6)
    limits = lift.spec.mount_mutation
    assert np.all(np.abs(delta[:3, 3]) <= limits.translation_m + 1e-9)
    assert np.all(
        np.abs(Rotation.from_matrix(delta[:3, :3]).as_euler("xyz", degrees=True)) <= limits.rotation_deg + 1e-6
    )
    assert np.linalg.norm(delta[:3, 3]) > 1e-3
    # Nothing else moves, and the next episode gets the canonical mount back.
    np.testing.assert_allclose(mounted["T_world_cam"]["agentview"], official["T_world_cam"]["agentview"], atol=1e-12)
    np.testing.assert_allclose(mounted["joint_positions"], official["joint_positions"], atol=1e-12)
    assert not np.array_equal(mounted["images"]["robot0_eye_in_hand"], official["images"]["robot0_eye_in_hand"])
    again = lift.reset(9, "official")
    np.testing.assert_array_equal(again["images"]["robot0_eye_in_hand"], official["images"]["robot0_eye_in_hand"])


def test_mount_combines_with_camera_and_layout_keeping_their_samples(lift):
    lift.reset(11, "camera+layout")
    first = lift.perturbation.to_dict()
    lift.reset(11, "camera+layout+mount")
    both = lift.perturbation.to_dict()
    for key in ("camera", "base", "scene", "extra"):
        assert both[key] == first[key]
    assert both["mounts"] and not first["mounts"]


def test_observation_carries_images_depth_and_calibration(lift):
    obs = lift.reset(1, "official")
    for cam in ("agentview", "robot0_eye_in_hand"):
        assert obs["images"][cam].shape == (96, 96, 3) and obs["images"][cam].dtype == np.uint8
        assert obs["depth"][cam].dtype == np.float32 and (obs["depth"][cam] > 0).mean() > 0.5
        assert obs["K"][cam].shape == (3, 3) and obs["T_world_cam"][cam].shape == (4, 4)
    assert obs["joint_positions"].shape == (7,) and 0.0 <= obs["gripper"]["right"] <= 1.0
    assert obs["instruction"] == "lift the red cube"


def test_the_scripted_expert_lifts_the_cube(lift):
    expert = ScriptedExpert("lift", lift.arm_order)
    result = rollout(expert, "lift", "panda", "camera+layout", 0, env=lift)
    assert result.success and result.steps < lift.spec.horizon
    assert result.perturbation["condition"] == "camera+layout" and result.perturbation["base"] is not None
    assert 0.6 <= expert.speed <= 1.6
    # The outcome columns: the grasp brought the TCP to the cube, whose centre rose past Lift's success height
    # (4 cm above the table, about 2 cm above its resting centre).
    assert result.min_tcp_object_m < 0.02 and 0.015 < result.max_object_lift_m < 0.5


def test_bad_benchmark_arguments_are_refused(lift):
    with pytest.raises(ValueError, match="unknown benchmark condition"):
        lift.reset(0, "sideways")
    with pytest.raises(ValueError, match="runs with robots"):
        BenchmarkEnv("lift", "panda_pair")
    with pytest.raises(ValueError, match="unknown task"):
        BenchmarkEnv("juggle", "panda")


def test_a_two_arm_robot_moves_as_one_body_under_layout_mutation():
    """Both bases take one rigid motion, so FK from the robot model still matches the live sim."""
    with BenchmarkEnv("two_arm_lift", "panda_pair") as env:
        for seed in (3, 4):
            obs = env.reset(seed, "layout", render=False)
            assert np.abs(env.perturbation.base.rotation_deg).max() > 0.5
            fk = env.robot.fk(obs["joint_positions"])
            for arm, T in obs["T_base_tcp"].items():
                np.testing.assert_allclose(fk[arm], T, atol=1e-6)


def test_robosuite_notices_stay_out_of_the_output_but_its_warnings_do_not():
    # A fresh process: robosuite prints its notices once, when first imported.
    code = (
        "import logging\n"
        "from dexbev.sim.benchmark import BenchmarkEnv\n"
        "with BenchmarkEnv('lift', 'panda') as env:\n"
        "    env.reset(0, 'official')\n"
        "logging.getLogger('robosuite_logs').warning('a real problem')\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/", timeout=300)
    assert run.returncode == 0, run.stderr
    out = run.stdout + run.stderr
    assert "a real problem" in out
    for notice in ("No private macro file", "robosuite_models", "mink-based", "Loading controller configuration"):
        assert notice not in out, out


def test_the_outcome_tracker_measures_the_reach_to_the_object_and_to_its_target():
    from dexbev.sim.benchmark import OutcomeTracker

    def pose(x, y, z):
        T = np.eye(4)
        T[:3, 3] = (x, y, z)
        return T

    def obs(tcp, cube_a=(0.0, 0.0, 0.8)):
        return {
            "object_poses": {"cubeA": pose(*cube_a), "cubeB": pose(0.1, 0.0, 0.8)},
            "T_world_base": pose(-0.5, 0.0, 0.0),
            "T_base_tcp": {"right": pose(*tcp)},
        }

    tracker = OutcomeTracker(obs((0.3, 0.0, 1.0)))  # the TCP at (-0.2, 0, 1.0) in the world
    for tcp in [(0.3, 0.0, 1.0), (0.6, 0.0, 0.82), (0.55, 0.0, 0.9)]:  # over the target cube, 2 cm above it
        tracker.update(obs(tcp))
    tracker.update(obs((0.55, 0.0, 0.9), cube_a=(0.03, 0.04, 0.85)))  # the object moved: 5 cm from the target
    got = tracker.fields()
    assert got["min_tcp_target_m"] == pytest.approx(0.02)
    assert got["min_tcp_object_m"] == pytest.approx(np.linalg.norm([0.02, 0.04, 0.05]))  # after the object moved
    assert got["max_object_lift_m"] == pytest.approx(0.05)
    assert got["final_target_m"] == pytest.approx(np.hypot(0.07, 0.04))
