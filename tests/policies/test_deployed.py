"""`dexbev.policies.load(...).act()` on a raw observation: the same chunk as the benchmark's own adapter, returned as
TCP poses in the robot's base frame; bad observations are clear errors."""

from pathlib import Path

import numpy as np
import pytest

from dexbev.policies import load
from dexbev.policies.flow.deployed import BadObservation
from dexbev.sim.benchmark import deploy_observation

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINT = ROOT / "checkpoints" / "result_dexbev" / "checkpoint.pt"


@pytest.fixture(scope="module")
def scene():
    from dexbev.serve import bev_frame_of
    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "camera+layout")
        yield env, obs, bev_frame_of("sim_lift_panda_100", CHECKPOINT)


def test_act_gives_the_benchmark_adapters_chunk_as_base_frame_tcp_poses(scene):
    from dexbev.policies.flow.checkpoint import load_policy
    from dexbev.policies.flow.observation import PolicyChunks

    env, obs, T_given = scene
    policy = load(CHECKPOINT, "panda", T_world_bev=T_given, seed=3)
    out = policy.act(deploy_observation(obs, env.robot))
    # A checkpoint in the table's frame places it on the table the observation shows; one in a fixed frame keeps it.
    T_world_bev = out["T_world_bev"] if T_given is None else T_given
    np.testing.assert_array_equal(out["T_world_bev"], T_world_bev)
    model, state = load_policy(CHECKPOINT)
    reference = PolicyChunks(model, state["tasks"], state["grid"], env.robot, state["objects"], 3, 0.5)(
        obs, T_world_bev
    )
    np.testing.assert_allclose(out["actions"], reference, atol=1e-6)
    steps = int(model.cfg.chunk_steps)
    assert out["tcp_poses"].shape == (steps, 1, 4, 4) and out["gripper"].shape == (steps, 1)
    world = obs["T_world_base"] @ out["tcp_poses"][:, 0]  # the chunk's positions, back in the world
    np.testing.assert_allclose(
        world[:, :3, 3], reference[:, :3] @ T_world_bev[:3, :3].T + T_world_bev[:3, 3], atol=1e-6
    )
    np.testing.assert_allclose(out["gripper"][:, 0], np.clip(reference[:, 9], 0, 1), atol=1e-6)
    again = load(CHECKPOINT, "panda", T_world_bev=T_given, seed=3).act(deploy_observation(obs, env.robot))
    np.testing.assert_array_equal(again["actions"], out["actions"])  # the same seed, the same chunk


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda o: o["images"].pop("robot0_eye_in_hand"), r"camera 'robot0_eye_in_hand': missing images"),
        (lambda o: o["depth"].pop("agentview"), r"camera 'agentview': missing depth"),
        (lambda o: o.update(joint_positions=o["joint_positions"][:5]), r"joint_positions must have shape \(7,\)"),
        (
            lambda o: o["T_world_cam"]["agentview"].__setitem__((0, 3), np.nan),
            r"T_world_cam\['agentview'\].*non-finite",
        ),
        (lambda o: o.update(T_world_base=np.full((4, 4), 2.0)), r"T_world_base is not a rigid transform"),
        (lambda o: o.update(instruction="fold the cloth"), r"instruction 'fold the cloth' is not one of"),
        (lambda o: o.update(images=list(o["images"].values())), r"images must be a dict camera -> array, got list"),
        (
            lambda o: o["images"].update(agentview=o["images"]["agentview"].astype(np.float32)),
            r"must be \(H, W, 3\) uint8",
        ),
    ],
)
def test_bad_observations_are_named(scene, damage, match):
    env, obs, T_world_bev = scene
    raw = deploy_observation(obs, env.robot)
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    raw["T_world_cam"] = {k: v.copy() for k, v in raw["T_world_cam"].items()}
    damage(raw)
    with pytest.raises(BadObservation, match=match):
        load(CHECKPOINT, "panda", T_world_bev=T_world_bev).act(raw)


def test_a_robot_the_checkpoint_never_saw_is_refused():
    with pytest.raises(ValueError, match=r"trained on the robots \['panda', 'ur5e'\], not 'iiwa'"):
        load(CHECKPOINT, "iiwa", T_world_bev=np.eye(4))
