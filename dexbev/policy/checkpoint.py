"""Policy checkpoints: the one file format between training and everything that runs a policy.

A checkpoint is a plain dict of tensors, numbers and strings, so ``torch.load(..., weights_only=True)``
reads it safely: ``state_dict`` (the weights), ``policy`` (``PolicyConfig.to_dict()``) and the run's
record (experiment, steps, BEV grid, chunk spacing, the caches it was trained on, its lineage).
"""

from __future__ import annotations

from pathlib import Path

import torch

from dexbev.io import atomic_path
from dexbev.policy.configuration import PolicyConfig
from dexbev.policy.modeling import FlowPolicy


def save_checkpoint(path: str | Path, state_dict: dict, policy: PolicyConfig, **record) -> Path:
    """Write a checkpoint atomically: the weights, the policy config and the run's ``record``."""
    with atomic_path(Path(path)) as tmp:
        torch.save({"state_dict": state_dict, "policy": policy.to_dict(), **record}, tmp)
    return Path(path)


def read_checkpoint(checkpoint: str | Path) -> dict:
    """A checkpoint's whole dict (safe loading: ``weights_only=True``): a flow policy's, or a LeRobot baseline's
    (its ``lerobot`` entry, ``dexbev.policy.lerobot_baselines``)."""
    return torch.load(checkpoint, map_location="cpu", weights_only=True)


def flow_policy(state: dict) -> FlowPolicy:
    """The flow policy of a checkpoint's dict, in eval mode."""
    if "lerobot" in state:
        raise ValueError(f"checkpoint of {state.get('experiment')!r} holds a LeRobot {state['lerobot']['type']} policy")
    model = FlowPolicy(PolicyConfig.from_dict(state["policy"]))
    model.load_state_dict(state["state_dict"])
    return model.eval()


def load_policy(checkpoint: str | Path) -> tuple[FlowPolicy, dict]:
    """Rebuild the flow policy from a checkpoint; returns it in eval mode and the checkpoint's whole dict."""
    state = read_checkpoint(checkpoint)
    return flow_policy(state), state
