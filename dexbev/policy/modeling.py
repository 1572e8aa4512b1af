"""``BevFlowPolicy``: BEV image + 3D positional embedding -> conv backbone -> flow-matching action expert.

Observation: ``bev_rgb`` (B, R, R, 3) uint8, ``bev_height`` (B, R, R) (NaN where empty), ``proprio``
(B, 20), ``task_id`` (B,). The BEV vertex map ``(x_c, y_c, height)`` (plus occupancy) is embedded by
a patch convolution and added to the RGB patch embedding: the paper's 3D positional embedding. The action expert is
a velocity field ``v(a_sigma, sigma, c)`` trained with the flow-matching loss
``|| v(sigma a1 + (1 - sigma) a0, sigma, c) - (a1 - a0) ||^2``; actions are the chunk relative to
the current state (positions) and normalised with the training-set statistics.
"""

from __future__ import annotations

import torch
from torch import nn

from dexbev.policy.configuration import PolicyConfig

PATCH = 4


def _block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.GroupNorm(4, c_out), nn.SiLU(),
        nn.Conv2d(c_out, c_out, 3, stride=2, padding=1), nn.GroupNorm(4, c_out), nn.SiLU(),
    )


class BevFlowPolicy(nn.Module):
    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        c0 = cfg.channels[0]
        # A 4x4 patch embedding (as ViTs do) keeps the first stage cheap at 224^2 on a CPU.
        self.stem = nn.Conv2d(3, c0, PATCH, stride=PATCH)
        self.pos_embed = nn.Conv2d(4, c0, PATCH, stride=PATCH)  # (x, y, height, occupied) per pixel -> features
        stages, c_in = [], c0
        for c in cfg.channels[1:]:
            stages.append(_block(c_in, c))
            c_in = c
        self.backbone = nn.Sequential(*stages)
        self.obs_proj = nn.Linear(c_in + cfg.state_dim, cfg.width)
        self.task_embed = nn.Embedding(max(1, cfg.n_tasks), cfg.width)
        a_dim = cfg.chunk_steps * cfg.state_dim
        self.expert = nn.Sequential(
            nn.Linear(a_dim + cfg.width + 1, 2 * cfg.width), nn.SiLU(),
            nn.Linear(2 * cfg.width, 2 * cfg.width), nn.SiLU(),
            nn.Linear(2 * cfg.width, a_dim),
        )
        mean = torch.tensor(cfg.action_mean or [0.0] * a_dim, dtype=torch.float32)
        std = torch.tensor(cfg.action_std or [1.0] * a_dim, dtype=torch.float32)
        self.register_buffer("action_mean", mean)
        self.register_buffer("action_std", std.clamp_min(1e-3))

    def encode(self, bev_rgb, bev_height, proprio, task_id) -> torch.Tensor:
        rgb = bev_rgb.permute(0, 3, 1, 2).float() / 255.0
        h = bev_height.float()
        occupied = ~torch.isnan(h)
        lo, hi = self.cfg.height_range
        h = torch.where(occupied, (h - lo) / (hi - lo), torch.zeros_like(h))
        R = h.shape[-1]
        axis = torch.linspace(-1.0, 1.0, R, device=h.device)
        y, x = torch.meshgrid(-axis, axis, indexing="ij")  # +y points up the image (DESIGN.md §3)
        pos = torch.stack([x.expand_as(h), y.expand_as(h), h, occupied.float()], dim=1)
        f = self.stem(rgb) + self.pos_embed(pos)
        f = self.backbone(f).mean(dim=(2, 3))
        return self.obs_proj(torch.cat([f, proprio.float()], dim=-1)) + self.task_embed(task_id.long())

    def velocity(self, a_sigma, sigma, c) -> torch.Tensor:
        return self.expert(torch.cat([a_sigma, c, sigma[:, None]], dim=-1))

    def relative(self, actions, proprio) -> torch.Tensor:
        """(B, M, 20) absolute chunk -> normalised (B, M*20), positions relative to the current state."""
        rel = actions.clone()
        for s in range(0, self.cfg.state_dim, 10):
            rel[..., s:s + 3] = actions[..., s:s + 3] - proprio[:, None, s:s + 3]
        return (rel.flatten(1) - self.action_mean) / self.action_std

    def absolute(self, normalised, proprio) -> torch.Tensor:
        rel = (normalised * self.action_std + self.action_mean).view(-1, self.cfg.chunk_steps, self.cfg.state_dim)
        out = rel.clone()
        for s in range(0, self.cfg.state_dim, 10):
            out[..., s:s + 3] = rel[..., s:s + 3] + proprio[:, None, s:s + 3]
        return out

    def forward(self, batch: dict) -> torch.Tensor:
        """The training loss (so DistributedDataParallel, which wraps ``forward``, averages its gradients)."""
        return self.loss(batch)

    def loss(self, batch: dict) -> torch.Tensor:
        c = self.encode(batch["bev_rgb"], batch["bev_height"], batch["proprio"], batch["task_id"])
        a1 = self.relative(batch["actions"].float(), batch["proprio"].float())
        a0 = torch.randn_like(a1)
        sigma = torch.rand(a1.shape[0], device=a1.device)
        a_sigma = sigma[:, None] * a1 + (1 - sigma[:, None]) * a0
        return ((self.velocity(a_sigma, sigma, c) - (a1 - a0)) ** 2).mean()

    @torch.inference_mode()
    def sample(self, bev_rgb, bev_height, proprio, task_id, generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, M, 20) absolute action chunks, by Euler integration of the flow from Gaussian noise."""
        c = self.encode(bev_rgb, bev_height, proprio, task_id)
        a = torch.randn(c.shape[0], self.cfg.chunk_steps * self.cfg.state_dim, generator=generator, device=c.device)
        n = self.cfg.flow_steps
        for k in range(n):
            sigma = torch.full((c.shape[0],), k / n, device=c.device)
            a = a + self.velocity(a, sigma, c) / n
        return self.absolute(a, proprio.float())
