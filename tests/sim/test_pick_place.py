"""The pick-and-place task of our own design (``CubeToPlate``, task ``pick_place``): its placement keeps the plate out
of the wrist camera's view at grasp time, the scripted expert solves it on both robots under the full perturbation,
and the success check is robosuite's simulator state, not the expert's plan."""

import mujoco
import numpy as np
import pytest

from dexbev.geometry.camera import aligned_vertex_map
from dexbev.sim.benchmark import BenchmarkEnv, rollout
from dexbev.sim.experts import ScriptedExpert
from dexbev.sim.tasks import PLATE_DISTANCE, PLATE_HALF, PLATE_RANGE, sample_placement


def test_placement_keeps_the_plate_apart_and_on_the_table():
    rng = np.random.default_rng(0)
    for _ in range(500):
        cube, plate, _, _ = sample_placement(rng)
        assert PLATE_DISTANCE[0] <= np.linalg.norm(plate - cube) <= PLATE_DISTANCE[1]
        (x_lo, x_hi), (y_lo, y_hi) = PLATE_RANGE
        assert x_lo <= plate[0] <= x_hi and y_lo <= plate[1] <= y_hi


@pytest.mark.parametrize("robot", ["panda", "ur5e"])
def test_the_expert_puts_the_cube_on_the_plate_under_the_full_perturbation(robot):
    with BenchmarkEnv("pick_place", robot) as env:
        expert = ScriptedExpert("pick_place", env.arm_order)
        result = rollout(expert, "pick_place", robot, "camera+layout+mount", 5000, env=env)
        assert result.success and result.steps < env.spec.horizon
        poses = env.object_poses()
        local = np.linalg.inv(poses["plate"]) @ poses["cube"]
        assert np.all(np.abs(local[:2, 3]) <= PLATE_HALF[:2])  # resting over the plate, as the check said


def test_the_plate_is_outside_the_wrist_view_at_grasp_time_and_success_needs_it():
    with BenchmarkEnv("pick_place", "panda") as env:
        obs = env.reset(5001, "official")
        expert = ScriptedExpert("pick_place", env.arm_order)
        expert.reset(5001)
        while len(expert._plan) == 0 or len(expert._plan) > 6:  # until the gripper closes on the cube
            obs, _ = env.step(expert.act(obs)[0])
        wrist = env.spec.wrist[0]
        points = aligned_vertex_map(obs["depth"][wrist], obs["K"][wrist], obs["T_world_cam"][wrist])
        plate = env.object_poses()["plate"]
        near_plate = np.linalg.norm(points[..., :2] - plate[:2, 3], axis=-1) < PLATE_HALF[0]
        assert not np.any(near_plate & np.isfinite(points[..., 0]))
        # The cube set down beside the plate, released, is not a success.
        m, d = env.model, env.data
        joint = m.body_jntadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, env.env.cube.root_body)]
        adr = m.jnt_qposadr[joint]
        d.qpos[adr : adr + 3] = plate[:3, 3] + np.array([0.12, 0.0, 0.02])
        mujoco.mj_forward(m, d)
        assert not env.env._check_success()
        d.qpos[adr : adr + 3] = plate[:3, 3] + np.array([0.0, 0.0, PLATE_HALF[2] + 0.02])
        mujoco.mj_forward(m, d)
        assert env.env.cube_on_plate()
