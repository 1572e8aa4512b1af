"""OscStepper against robosuite's own env.step: the same states along whole expert episodes, and a clear refusal."""

import numpy as np
import pytest

from dexbev.sim.benchmark import BenchmarkEnv
from dexbev.sim.experts import ScriptedExpert
from dexbev.sim.osc_stepper import OscStepper


def _expert_states(env: BenchmarkEnv, seed: int) -> tuple[np.ndarray, bool]:
    obs = env.reset(seed, "camera+layout", render=False)
    expert = ScriptedExpert(env.task, env.arm_order)
    expert.reset(seed)
    states, success = [], False
    while env.steps < env.spec.horizon and not success:
        for action in np.atleast_2d(expert.act(obs)):
            obs, success = env.step(action, render=False)
            states.append(np.concatenate([env.data.qpos, env.data.qvel, env.data.ctrl]))
            if success:
                break
    return np.array(states), success


@pytest.mark.parametrize("task, robot", [("lift", "panda"), ("lift", "ur5e"), ("two_arm_lift", "panda_pair")])
def test_stepper_follows_robosuite_step_along_an_expert_episode(task, robot):
    with BenchmarkEnv(task, robot) as env:
        assert env.use_osc_stepper  # the benchmark's arms are what it reproduces
        env.use_osc_stepper = False
        reference, reference_success = _expert_states(env, 11)
        assert env._stepper is None
        env.use_osc_stepper = True
        fast, fast_success = _expert_states(env, 11)
        assert isinstance(env._stepper, OscStepper)
    # The expert closes the loop on these states, so any controller difference would also change the actions.
    assert reference_success and fast_success and len(fast) == len(reference) > 40
    np.testing.assert_allclose(fast, reference, rtol=0, atol=1e-9)


def test_stepper_refuses_what_it_does_not_reproduce():
    import robosuite

    env = robosuite.make(
        "Lift",
        robots="Panda",
        has_renderer=False,
        has_offscreen_renderer=False,
        use_camera_obs=False,
        lite_physics=False,
    )
    try:
        assert "full physics" in OscStepper.unsupported(env)
        with pytest.raises(ValueError, match="OscStepper: the environment runs full physics"):
            OscStepper(env)
    finally:
        env.close()
