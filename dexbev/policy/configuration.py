"""``PolicyConfig``: every knob of the policy, with its default and what it does."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class PolicyConfig:
    #: Channels of the backbone's stages (each halves the resolution twice: stride-2 conv, stride-2 conv).
    channels: tuple[int, ...] = (16, 32, 64)
    #: Width of the fused observation embedding and of the action expert's hidden layers.
    width: int = 128
    #: Actions per chunk (M) and per-step state size (20-D, two arm slots, DESIGN.md §3).
    chunk_steps: int = 16
    state_dim: int = 20
    #: Number of task ids the task embedding covers.
    n_tasks: int = 1
    #: Euler steps when sampling an action chunk (integrating the flow from noise to actions).
    flow_steps: int = 10
    #: Height range (m) mapped to [0, 1] in the 3D positional embedding (x and y span the BEV square).
    height_range: tuple[float, float] = (-0.3, 1.0)
    #: Normalisation of actions and proprioception, fitted on the training set (mean, std per entry).
    action_mean: list[float] = field(default_factory=list)
    action_std: list[float] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        d["height_range"] = list(self.height_range)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PolicyConfig":
        d = dict(d)
        d["channels"] = tuple(d["channels"])
        d["height_range"] = tuple(d["height_range"])
        return cls(**d)
