"""Small data transforms applied in a declared order (openpi's way): here, the frame actions and
proprioception are expressed in. The Dex-BEV policies use the shared BEV frame; the 2D ablation uses each
robot's base frame (X-VLA's convention), so its inputs do not say where the robot stands on the table."""

from __future__ import annotations

import torch

from dexbev.layout import ARM_DIM, ARM_SLOTS


def rot6d_to_matrix(r6: torch.Tensor) -> torch.Tensor:
    """(..., 6) ``[r11, r21, r31, r12, r22, r32]`` -> (..., 3, 3) by Gram-Schmidt (docs/design.md#conventions)."""
    a, b = r6[..., :3], r6[..., 3:6]
    x = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    y = b - (x * b).sum(-1, keepdim=True) * x
    y = y / y.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return torch.stack([x, y, torch.cross(x, y, dim=-1)], dim=-1)


def change_frame(state: torch.Tensor, T_new_old: torch.Tensor) -> torch.Tensor:
    """(B, ..., 20) layout vectors re-expressed by ``T_new_old`` (B, 4, 4): positions mapped, rotations turned,
    grippers unchanged. An empty arm slot (zeros) maps to a translation only; its entries carry no loss."""
    shape = state.shape
    s = state.reshape(shape[0], -1, ARM_SLOTS, ARM_DIM)
    R, t = T_new_old[:, None, None, :3, :3], T_new_old[:, None, None, :3, 3]
    p = (R @ s[..., :3, None])[..., 0] + t
    rot = R @ rot6d_to_matrix(s[..., 3:9])
    r6 = torch.cat([rot[..., :, 0], rot[..., :, 1]], dim=-1)
    return torch.cat([p, r6, s[..., 9:]], dim=-1).reshape(shape)


def invert(T: torch.Tensor) -> torch.Tensor:
    R, t = T[..., :3, :3], T[..., :3, 3:]
    out = torch.zeros_like(T)
    out[..., :3, :3] = R.transpose(-1, -2)
    out[..., :3, 3:] = -R.transpose(-1, -2) @ t
    out[..., 3, 3] = 1.0
    return out
