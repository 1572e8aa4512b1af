"""The policy's parts against closed forms, and the privileged-state policy end to end on the session's sim cache."""

import math

import numpy as np
import pytest
import torch

from dexbev.policy import FlowPolicy, PolicyConfig
from dexbev.train import learning_rate


def _batch(n=8, R=32, M=4, objects=0):
    g = torch.Generator().manual_seed(0)
    batch = {"bev_rgb": torch.randint(0, 255, (n, R, R, 3), dtype=torch.uint8, generator=g),
             "bev_height": torch.rand(n, R, R, generator=g), "proprio": torch.rand(n, 20, generator=g),
             "actions": torch.rand(n, M, 20, generator=g), "task_id": torch.zeros(n, dtype=torch.int32),
             "arm_mask": torch.tensor([[True, False]] * n)}
    if objects:
        batch["object_state"] = torch.rand(n, 9 * objects, generator=g)
    return batch


def test_the_empty_arm_slot_carries_no_loss():
    torch.manual_seed(0)
    model = FlowPolicy(PolicyConfig(chunk_steps=4, channels=(8, 16), width=32))
    batch = _batch()
    torch.manual_seed(1)
    a = model.loss(batch)
    batch["actions"][..., 10:] += 100.0  # garbage in the second (empty) arm slot
    torch.manual_seed(1)
    assert model.loss(batch).item() == pytest.approx(a.item(), rel=1e-6)


def test_flow_times_favour_the_noisy_end_as_the_beta_law_says():
    cfg = PolicyConfig(time_beta=(1.5, 1.0), time_max=0.999)
    sigma = FlowPolicy(cfg).expert.sample_times(200_000, "cpu")
    assert float(sigma.mean()) == pytest.approx(0.999 * (1 - 1.5 / 2.5), abs=3e-3)  # E[Beta(a, b)] = a / (a + b)
    assert float((sigma < 0.5).float().mean()) == pytest.approx(1 - 0.5 ** 1.5, abs=3e-3)  # P(B > 0.5) for Beta(1.5, 1)


def test_warmup_then_cosine():
    assert learning_rate(0, 100, 1.0, 10) == pytest.approx(0.1)
    assert learning_rate(9, 100, 1.0, 10) == pytest.approx(1.0)
    assert learning_rate(55, 100, 1.0, 10) == pytest.approx(0.5 * (1 + math.cos(math.pi * 0.5)))
    assert learning_rate(100, 100, 1.0, 10) == pytest.approx(0.0, abs=1e-12)


def test_the_state_encoder_needs_object_state():
    with pytest.raises(ValueError, match="needs the privileged object state"):
        PolicyConfig(encoder="state")
    model = FlowPolicy(PolicyConfig(encoder="state", object_dim=9, chunk_steps=4, width=32))
    chunk = model.sample(_batch(objects=1))
    assert chunk.shape == (8, 4, 20) and torch.isfinite(chunk).all()


def test_a_state_policy_trains_on_the_sim_cache_and_acts_from_the_simulator(sim_storage, tmp_path):
    from dexbev.config import load_experiment_config
    from dexbev.evaluate import PolicyChunks, bev_frame
    from dexbev.sim.benchmark import BenchmarkEnv
    from dexbev.train import load_policy, train

    storage, out = sim_storage
    assert "object_state" in out["cache"]["fields"] and out["cache"]["objects"] == ["cube"]
    exp = load_experiment_config("ladder_state", ["train.steps=30", "train.batch_size=16", "train.warmup_steps=3"])
    result = train(exp, [storage / "cache" / "sim_lift_panda"], tmp_path, progress=False)
    model, state = load_policy(result["checkpoint"])
    assert state["weights"] == "ema" and state["objects"] == ["cube"] and np.isfinite(result["final_loss"])
    bev = dict(out["aligned"].info.bev)
    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "official", render=False)
        chunks = PolicyChunks(model, state["tasks"], bev, env.robot, state["objects"])
        assert not chunks.needs_images
        T_world_bev = bev_frame(bev)(obs)
        x = chunks.observation(obs, T_world_bev)
        cube_bev = np.linalg.inv(T_world_bev) @ obs["object_poses"]["cube"]
        np.testing.assert_allclose(x["object_state"][0, :3].numpy(), cube_bev[:3, 3], atol=1e-6)
        assert chunks(obs, T_world_bev).shape == (out["cache"]["chunk"]["steps"], 20)
