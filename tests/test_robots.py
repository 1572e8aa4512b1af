"""The robot registry: MuJoCo FK against robosuite's live simulation, and the TCP between the pads."""

import mujoco
import numpy as np
import pytest

from dexbev.geometry import invert_transform, quat_to_matrix
from dexbev.robots import load_robot, robot_names

SINGLE_ARM = {"panda": "Panda", "ur5e": "UR5e", "kinova3": "Kinova3", "iiwa": "IIWA"}


def test_registry_lists_the_required_robots():
    assert {"panda", "ur5e", "kinova3", "iiwa", "panda_pair"} <= set(robot_names())
    assert load_robot("panda_pair").arm_names == ["left", "right"]


def make_env(task, robots, **kw):
    import robosuite

    return robosuite.make(
        task,
        robots=robots,
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        use_object_obs=False,
        ignore_done=True,
        **kw,
    )


def random_joint_positions(robot, model, rng):
    """Uniform within the joint limits (or +-pi for unlimited joints)."""
    q = []
    for name in robot.joint_names:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
        q.append(rng.uniform(lo, hi))
    return np.array(q)


@pytest.mark.parametrize(
    "name, task, robots, kw",
    [(n, "Lift", cls, {}) for n, cls in SINGLE_ARM.items()]
    + [("panda_pair", "TwoArmLift", ["Panda", "Panda"], {"env_configuration": "parallel"})],
)
def test_fk_equals_the_live_simulation(name, task, robots, kw):
    rng = np.random.default_rng(7)
    robot = load_robot(name)
    env = make_env(task, robots, **kw)
    try:
        model, data = env.sim.model._model, env.sim.data._data
        qadr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in robot.joint_names]
        # robosuite names the arms of a two-robot setup robot0 / robot1; ours are right / left.
        prefix = {"right": "robot0", "left": "robot1"} if len(robot.arms) == 2 else {"right": "robot0"}
        R_hand_site = {}
        for _ in range(5):
            q = random_joint_positions(robot, robot.model, rng)
            data.qpos[qadr] = q
            env.sim.forward()
            fk = robot.fk(q)
            live = robot.tcp_poses(model, data)
            obs = env._get_observations(force_update=True)
            T_world_base = robot.base_pose(model, data)
            for arm in robot.arms:
                np.testing.assert_allclose(fk[arm], live[arm], atol=1e-9)
                # robosuite's own end-effector observables: the grip site's position (our TCP minus
                # its offset) and the hand's orientation, rigidly attached to the grip site.
                T_world_site = T_world_base @ fk[arm] @ invert_transform(robot.arms[arm].T_site_tcp)
                np.testing.assert_allclose(T_world_site[:3, 3], obs[f"{prefix[arm]}_eef_pos"], atol=1e-6)
                R = quat_to_matrix(obs[f"{prefix[arm]}_eef_quat"]).T @ T_world_site[:3, :3]
                np.testing.assert_allclose(R_hand_site.setdefault(arm, R), R, atol=1e-5)
                np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-5)  # the two share the approach axis
    finally:
        env.close()


def pad_geoms(model, arm_site_prefix):
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "" for i in range(model.ngeom)]
    return [i for i, n in enumerate(names) if n.startswith(arm_site_prefix) and "pad" in n and "collision" in n]


@pytest.mark.parametrize("name, cls", list(SINGLE_ARM.items()))
def test_tcp_sits_between_the_finger_pads_open_and_closed(name, cls):
    robot = load_robot(name)
    arm = robot.arms["right"]
    env = make_env("Lift", cls)
    try:
        env.reset()
        model, data = env.sim.model._model, env.sim.data._data
        pads = pad_geoms(model, arm.tcp_site.rsplit("_", 2)[0])
        assert len(pads) == 2
        for grip in (-1.0, 1.0):  # open, then closed (on air)
            action = np.zeros(env.action_dim)
            action[-1] = grip
            for _ in range(25):
                env.step(action)
            T_world_tcp = robot.base_pose(model, data) @ robot.tcp_poses(model, data)["right"]
            a, b = data.geom_xpos[pads[0]], data.geom_xpos[pads[1]]
            p = T_world_tcp[:3, 3]
            t = np.dot(p - a, b - a) / np.dot(b - a, b - a)
            lateral = np.linalg.norm(p - (a + t * (b - a)))
            assert 0.0 < t < 1.0, f"{name}: TCP not between the pads along the jaw line (t={t:.2f})"
            assert lateral < 0.012, f"{name}: TCP {lateral * 1000:.1f} mm off the line between the pads"
            if grip < 0:  # wide open, the jaw line runs along the TCP's x axis
                jaw = (b - a) / np.linalg.norm(b - a)
                assert abs(np.dot(jaw, T_world_tcp[:3, 0])) > 0.99
            state = robot.gripper_state(model, data)["right"]
            assert (state < 0.3) if grip < 0 else (state > 0.4), f"{name}: gripper state {state:.2f} for action {grip}"
    finally:
        env.close()


def test_bad_robot_configs_are_named(tmp_path, monkeypatch):
    (tmp_path / "robot").mkdir()
    (tmp_path / "robot" / "broken.yaml").write_text("name: broken\nmodel: {source: robosuite, robots: []}\n")
    monkeypatch.setenv("DEXBEV_CONF_DIR", str(tmp_path))
    with pytest.raises(ValueError, match="broken.yaml"):
        load_robot("broken")
    with pytest.raises(ValueError, match="unknown robot 'nope'"):
        load_robot("nope")
    with pytest.raises(ValueError, match="invalid robot name"):
        load_robot("../etc")


def test_fk_rejects_bad_joint_vectors():
    robot = load_robot("panda")
    with pytest.raises(ValueError, match="expected 7 joint positions"):
        robot.fk(np.zeros(6))
    with pytest.raises(ValueError, match="NaN"):
        robot.fk(np.full(7, np.nan))
    batch = robot.fk(np.tile(robot.home, (3, 1)))["right"]
    assert batch.shape == (3, 4, 4)
    np.testing.assert_allclose(batch[1], robot.fk(robot.home)["right"])
