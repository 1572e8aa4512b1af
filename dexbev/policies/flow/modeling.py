"""``FlowPolicy``: an observation encoder (``encoders``) + a task embedding -> the flow-matching action expert.

Actions are the chunk relative to the current state (positions; rotations and grippers absolute),
normalised with the training-set statistics; the loss masks the empty arm slot of single-arm robots.
Observations are dicts of tensors named as the BEV cache names them (``bev_rgb``, ``bev_height``,
``proprio``, ``object_state``, ``task_id``). Pure torch: no file access.
"""

from __future__ import annotations

import torch
from torch import nn

from dexbev.config import NOISE_SCALE
from dexbev.layout import ARM_DIM
from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.encoders import ENCODER_CLASSES
from dexbev.policies.flow.expert import FlowExpert
from dexbev.policies.flow.transforms import change_frame, invert


class FlowPolicy(nn.Module):
    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = ENCODER_CLASSES[cfg.encoder](cfg)
        self.task_embed = nn.Embedding(max(1, cfg.n_tasks), cfg.width)
        self.expert = FlowExpert(cfg)
        a_dim = cfg.chunk_steps * cfg.state_dim
        mean = torch.tensor(cfg.action_mean or [0.0] * a_dim, dtype=torch.float32)
        std = torch.tensor(cfg.action_std or [1.0] * a_dim, dtype=torch.float32)
        self.register_buffer("action_mean", mean)
        self.register_buffer("action_std", std.clamp_min(1e-3))

    @property
    def inputs(self) -> tuple[str, ...]:
        """The observation entries the policy reads (besides ``task_id``)."""
        return self.encoder.inputs + (("T_bev_base",) if self.cfg.frame == "base" else ())

    def in_policy_frame(self, batch: dict) -> dict:
        """``proprio`` (and ``actions``) in the policy's frame: the BEV frame, or the robot's base frame."""
        if self.cfg.frame == "bev":
            return batch
        T_base_bev = invert(batch["T_bev_base"].float())
        out = dict(batch)
        out["proprio"] = change_frame(batch["proprio"].float(), T_base_bev)
        if "actions" in batch:
            out["actions"] = change_frame(batch["actions"].float(), T_base_bev)
        return out

    def encode(self, obs: dict) -> torch.Tensor:
        c = self.encoder(obs)
        if getattr(self.encoder, "reads_language", False):  # its own language token
            return c
        return c + self.task_embed(obs["task_id"].long())

    def relative(self, actions, proprio) -> torch.Tensor:
        """(B, M, 20) absolute chunk -> normalised (B, M*20), positions relative to the current state."""
        rel = actions.clone()
        for s in range(0, self.cfg.state_dim, ARM_DIM):
            rel[..., s : s + 3] = actions[..., s : s + 3] - proprio[:, None, s : s + 3]
        return (rel.flatten(1) - self.action_mean) / self.action_std

    def absolute(self, normalised, proprio) -> torch.Tensor:
        rel = (normalised * self.action_std + self.action_mean).view(-1, self.cfg.chunk_steps, self.cfg.state_dim)
        out = rel.clone()
        for s in range(0, self.cfg.state_dim, ARM_DIM):
            out[..., s : s + 3] = rel[..., s : s + 3] + proprio[:, None, s : s + 3]
        return out

    def forward(self, batch: dict) -> torch.Tensor:
        """The training loss (so DistributedDataParallel, which wraps ``forward``, averages its gradients)."""
        return self.loss(batch)

    def loss(self, batch: dict) -> torch.Tensor:
        batch = self.in_policy_frame(batch)
        a1 = self.relative(batch["actions"].float(), batch["proprio"].float())
        weight = None
        if "arm_mask" in batch:  # entries of empty arm slots carry no signal
            per_step = batch["arm_mask"].float().repeat_interleave(ARM_DIM, dim=-1)  # (B, 20)
            weight = per_step.repeat(1, self.cfg.chunk_steps)  # (B, M*20), step-major like the flattened chunk
        return self.expert.loss(a1, self.encode(batch), weight)

    @torch.inference_mode()
    def sample(
        self, obs: dict, generator: torch.Generator | None = None, noise_scale: float = NOISE_SCALE
    ) -> torch.Tensor:
        """(B, M, 20) absolute action chunks in the BEV frame, by Euler integration of the flow from Gaussian noise
        (scaled by ``noise_scale``: ``FlowExpert.sample``)."""
        x = self.in_policy_frame(obs)
        chunk = self.absolute(self.expert.sample(self.encode(x), generator, noise_scale), x["proprio"].float())
        return chunk if self.cfg.frame == "bev" else change_frame(chunk, obs["T_bev_base"].float())
