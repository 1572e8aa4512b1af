"""The flow family's checkpoint entries: ``state_dict`` (the weights) and ``policy`` (``PolicyConfig.to_dict()``),
beside the run's record (``dexbev.policies.checkpoint``)."""

from __future__ import annotations

from pathlib import Path

from dexbev.config import TrainConfig
from dexbev.io import file_sha256
from dexbev.paths import project_path
from dexbev.policies.checkpoint import read_checkpoint, write_checkpoint
from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.modeling import FlowPolicy

FAMILY_NAME = "flow"


def save_checkpoint(path: str | Path, state_dict: dict, policy: PolicyConfig, **record) -> Path:
    """Write a flow checkpoint atomically: the weights, the policy config and the run's ``record``."""
    return write_checkpoint(path, FAMILY_NAME, state_dict=state_dict, policy=policy.to_dict(), **record)


def is_flow_checkpoint(state: dict) -> bool:
    """A flow checkpoint: recorded so, or (written before checkpoints named their family) a config and weights."""
    if "family" in state:
        return state["family"] == FAMILY_NAME
    return "policy" in state and "state_dict" in state


def flow_policy(state: dict) -> FlowPolicy:
    """The flow policy of a checkpoint's dict, in eval mode (a strict load)."""
    if not is_flow_checkpoint(state):
        raise ValueError(
            f"checkpoint of {state.get('experiment')!r} is not a flow policy's (family {state.get('family')!r})"
        )
    model = FlowPolicy(PolicyConfig.from_dict(state["policy"]))
    model.load_state_dict(state["state_dict"])
    return model.eval()


def load_policy(checkpoint: str | Path) -> tuple[FlowPolicy, dict]:
    """Rebuild the flow policy from a checkpoint; returns it in eval mode and the checkpoint's whole dict."""
    state = read_checkpoint(checkpoint)
    return flow_policy(state), state


def initial_checkpoint(exp, policy_cfg: PolicyConfig) -> dict | None:
    """The checkpoint named by ``train.init_checkpoint`` (relative paths from the project root), checked against
    the policy this experiment would build; None when training starts from scratch."""
    name = TrainConfig.of(exp).init_checkpoint
    if not name:
        return None
    path = project_path(name)
    if not path.is_file():
        raise FileNotFoundError(f"train.init_checkpoint: {path} does not exist")
    state = read_checkpoint(path)
    if not is_flow_checkpoint(state):
        raise ValueError(f"train.init_checkpoint: {path} is not a flow policy's checkpoint")
    old = state["policy"]
    for knob in ("encoder", "chunk_steps", "object_dim", "state_dim", "frame"):
        if old[knob] != getattr(policy_cfg, knob):
            raise ValueError(
                f"train.init_checkpoint: {path} has model.{knob} = {old[knob]!r}, this experiment's policy "
                f"{getattr(policy_cfg, knob)!r}"
            )
    if list(old["tasks"]) != list(policy_cfg.tasks):
        raise ValueError(
            f"train.init_checkpoint: {path} knows the tasks {old['tasks']}, the caches hold {list(policy_cfg.tasks)}"
        )
    state.update(path=str(name), sha256=file_sha256(path))
    return state
