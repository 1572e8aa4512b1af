"""A camera view re-rendered from a moved camera, by its own depth: the mount augmentation for cached data.

A wrist camera's mount differs between rigs and drifts. In simulation a moved mount can be rendered again; a cached
real view cannot, but a view with depth knows where each of its pixels is (its vertex map, in the BEV frame). So
the view is warped: every pixel's point is projected into the moved camera ``T_bev_cam @ delta``, the nearest point
wins each target pixel (a z-buffer), and the pixel keeps its colour and its point. ``T_bev_cam`` becomes the moved
pose, so the view, its vertex map and its calibration stay consistent, as a hand-eye calibration of the moved mount
would give them. What the original camera did not see stays empty (RGB 0, vertex NaN); one-pixel cracks between
splatted pixels are closed from a neighbour.
"""

from __future__ import annotations

import torch

_FAR = torch.iinfo(torch.int64).max


def warp_view(rgb: torch.Tensor, vertex: torch.Tensor, K: torch.Tensor, T_bev_cam: torch.Tensor, delta: torch.Tensor):
    """(rgb, vertex, T_bev_cam) of views (B, H, W, 3) uint8 / (B, H, W, 3) BEV-frame points (NaN where none) /
    (B, 4, 4), seen from the cameras moved by ``delta`` (B, 4, 4) in their own frames; ``K`` (B, 3, 3)."""
    B, H, W, _ = rgb.shape
    T_new = T_bev_cam.double() @ delta.double()
    R, t = T_new[:, :3, :3], T_new[:, :3, 3]
    points = vertex.double().reshape(B, -1, 3)
    p = (points - t[:, None]) @ R  # (R^T (X - t)) row-wise
    z = p[..., 2]
    valid = torch.isfinite(z) & (z > 1e-3)
    Kd = K.double()
    u = torch.round(Kd[:, None, 0, 0] * p[..., 0] / z + Kd[:, None, 0, 2])
    v = torch.round(Kd[:, None, 1, 1] * p[..., 1] / z + Kd[:, None, 1, 2])
    valid &= (u >= 0) & (u < W) & (v >= 0) & (v < H)
    n = H * W
    source = torch.arange(n).expand(B, n)
    target = (torch.arange(B)[:, None] * n + v.clamp(0, H - 1).long() * W + u.clamp(0, W - 1).long())[valid]
    # The nearest point wins: its depth in micrometres above, its pixel index below (n < 2^24).
    key = (torch.nan_to_num(z, nan=0.0) * 1e6).long().clamp(0, 2**38)[valid] << 24 | source[valid]
    best = torch.full((B * n,), _FAR, dtype=torch.int64).scatter_reduce(0, target, key, "amin")
    hit = best != _FAR
    winner = torch.where(hit, best & ((1 << 24) - 1), 0) + torch.arange(B).repeat_interleave(n) * n
    rgb_out = torch.where(hit[:, None], rgb.reshape(-1, 3)[winner], torch.zeros_like(rgb.reshape(-1, 3)))
    vertex_out = torch.where(
        hit[:, None], vertex.reshape(-1, 3)[winner], torch.full_like(vertex.reshape(-1, 3), float("nan"))
    )
    rgb_out, vertex_out, hit = rgb_out.reshape(B, H, W, 3), vertex_out.reshape(B, H, W, 3), hit.reshape(B, H, W)
    rgb_out, vertex_out = _close_cracks(rgb_out, vertex_out, hit)
    return rgb_out, vertex_out, T_new.to(T_bev_cam.dtype)


def _close_cracks(rgb: torch.Tensor, vertex: torch.Tensor, hit: torch.Tensor):
    """Empty pixels with a hit left and right, or above and below, take the first of those neighbours."""
    rgb, vertex = rgb.clone(), vertex.clone()
    for dim in (2, 1):
        before, after = hit.roll(1, dims=dim), hit.roll(-1, dims=dim)
        before.select(dim, 0).fill_(False)  # no wrapping around the image's edges
        after.select(dim, -1).fill_(False)
        crack = ~hit & before & after
        rgb[crack] = rgb.roll(1, dims=dim)[crack]
        vertex[crack] = vertex.roll(1, dims=dim)[crack]
        hit = hit | crack
    return rgb, vertex


def random_mounts(b: int, translation_m: float, rotation_deg: float, generator: torch.Generator) -> torch.Tensor:
    """(B, 4, 4) rigid motions: up to ``translation_m`` along and ``rotation_deg`` about each axis, uniform (the
    benchmark's ``mount`` condition samples the same box, extrinsic x-y-z angles)."""
    angles = torch.deg2rad((torch.rand(b, 3, generator=generator) * 2 - 1) * rotation_deg).double()
    c, s = torch.cos(angles), torch.sin(angles)
    one, zero = torch.ones(b, dtype=torch.float64), torch.zeros(b, dtype=torch.float64)
    Rx = torch.stack([one, zero, zero, zero, c[:, 0], -s[:, 0], zero, s[:, 0], c[:, 0]], -1).reshape(b, 3, 3)
    Ry = torch.stack([c[:, 1], zero, s[:, 1], zero, one, zero, -s[:, 1], zero, c[:, 1]], -1).reshape(b, 3, 3)
    Rz = torch.stack([c[:, 2], -s[:, 2], zero, s[:, 2], c[:, 2], zero, zero, zero, one], -1).reshape(b, 3, 3)
    T = torch.eye(4, dtype=torch.float64).repeat(b, 1, 1)
    T[:, :3, :3] = Rz @ Ry @ Rx
    T[:, :3, 3] = ((torch.rand(b, 3, generator=generator) * 2 - 1) * translation_m).double()
    return T
