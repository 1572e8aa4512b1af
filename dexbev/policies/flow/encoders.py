"""Observation encoders: a dict of observation tensors -> one (B, width) context vector for the action expert.

* ``BevEncoder``: the BEV image; its vertex map ``(x_c, y_c, height)`` (plus occupancy) is embedded by a
  patch convolution and added to the RGB patch embedding (the paper's 3D positional embedding), then a
  convolutional backbone, global pooling and the proprioception.
* ``StateEncoder``: the privileged-state baseline (diagnostic ladder step 2): proprioception and the
  simulator's object poses, normalised with training-set statistics, through an MLP.
* ``TokenEncoder`` (``dexbev.policies.flow.token_encoder``): the paper's encoder, view and BEV tokens with 3D
  positional embeddings fused by a transformer.
"""

from __future__ import annotations

import torch
from torch import nn

from dexbev.policies.flow.bev_input import bev_input, bev_input_channels
from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.layers import conv_block
from dexbev.policies.flow.token_encoder import TokenEncoder

PATCH = 4


class BevEncoder(nn.Module):
    """Reads ``bev_rgb`` (B, R, R, 3) uint8, ``bev_height`` (B, R, R) (NaN where empty), ``proprio`` (B, 20) and,
    with the ``robot`` BEV layer, ``bev_robot``."""

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        c0 = cfg.channels[0]
        # A 4x4 patch embedding (as ViTs do) keeps the first stage cheap at 224^2 on a CPU.
        self.stem = nn.Conv2d(bev_input_channels(cfg.bev_layers), c0, PATCH, stride=PATCH)
        self.pos_embed = nn.Conv2d(4, c0, PATCH, stride=PATCH)  # (x, y, height, occupied) per pixel -> features
        stages, c_in = [], c0
        for c in cfg.channels[1:]:
            stages.append(conv_block(c_in, c))
            c_in = c
        self.backbone = nn.Sequential(*stages)
        self.proj = nn.Linear(c_in + cfg.state_dim, cfg.width)

    @property
    def inputs(self) -> tuple[str, ...]:
        return ("bev_rgb", "bev_height", "proprio") + (("bev_robot",) if "robot" in self.cfg.bev_layers else ())

    def forward(self, obs: dict) -> torch.Tensor:
        h = obs["bev_height"].float()
        occupied = ~torch.isnan(h)
        rgb = bev_input(obs, self.cfg.bev_layers, self.cfg.roi_bounds[2], occupied)
        lo, hi = self.cfg.height_range
        h = torch.where(occupied, (h - lo) / (hi - lo), torch.zeros_like(h))
        R = h.shape[-1]
        axis = torch.linspace(-1.0, 1.0, R, device=h.device)
        y, x = torch.meshgrid(-axis, axis, indexing="ij")  # +y points up the image (docs/design.md#conventions)
        pos = torch.stack([x.expand_as(h), y.expand_as(h), h, occupied.float()], dim=1)
        f = self.backbone(self.stem(rgb) + self.pos_embed(pos)).mean(dim=(2, 3))
        return self.proj(torch.cat([f, obs["proprio"].float()], dim=-1))


class StateEncoder(nn.Module):
    """Reads ``proprio`` (B, 20) and ``object_state`` (B, 9K), normalised by ``obs_mean`` / ``obs_std``."""

    inputs = ("proprio", "object_state")

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        dim = cfg.state_dim + cfg.object_dim
        mean = torch.tensor(cfg.obs_mean or [0.0] * dim, dtype=torch.float32)
        std = torch.tensor(cfg.obs_std or [1.0] * dim, dtype=torch.float32)
        self.register_buffer("obs_mean", mean)
        self.register_buffer("obs_std", std.clamp_min(1e-3))
        layers, width = [], dim
        for _ in range(cfg.state_layers):
            layers += [nn.Linear(width, cfg.width), nn.SiLU()]
            width = cfg.width
        self.mlp = nn.Sequential(*layers, nn.Linear(width, cfg.width))

    def forward(self, obs: dict) -> torch.Tensor:
        x = torch.cat([obs["proprio"].float(), obs["object_state"].float()], dim=-1)
        return self.mlp((x - self.obs_mean) / self.obs_std)


# ----------------------------------------------------------------------------------------------


ENCODER_CLASSES = {"bev": BevEncoder, "state": StateEncoder, "dexbev": TokenEncoder}
