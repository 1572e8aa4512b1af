"""Data-parallel training under torchrun (2 CPU processes, gloo): the asset's `nproc_per_node` path."""

import json

import pytest
import torch

from dexbev.policies.flow.checkpoint import load_policy
from dexbev.train import train_distributed

pytestmark = pytest.mark.slow


def test_torchrun_two_processes_write_one_checkpoint(sim_storage, tmp_path):
    storage, _ = sim_storage
    out = tmp_path / "ddp"
    result = train_distributed(
        "demo", ["train.steps=6", "train.batch_size=8"], [storage / "cache" / "sim_lift_panda"], out, nproc=2
    )
    assert result["world_size"] == 2 and len(result["losses"]) == 6
    model, state = load_policy(out / "checkpoint.pt")
    assert state["steps"] == 6 and all(torch.isfinite(p).all() for p in model.parameters())
    assert json.loads((out / "result.json").read_text())["world_size"] == 2
