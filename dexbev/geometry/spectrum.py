"""Vertex spectra for RGB-only views: PETR's linear-increasing depth hypotheses (paper §3.3).

``d_j = d_min + (d_max - d_min) * j (j + 1) / (M (M + 1))`` for ``j = 0 .. M-1`` (so ``d_0 = d_min``),
and each pixel's M points ``T_bev_cam @ (K^-1 [u, v, 1]^T d_j)`` form an (H, W, M, 3) grid.
"""

from __future__ import annotations

import numpy as np

from dexbev.geometry import _kernels
from dexbev.geometry.camera import check_intrinsics
from dexbev.geometry.se3 import check_transform


def lid_depths(d_min: float, d_max: float, M: int) -> np.ndarray:
    """The M LID depth hypotheses (M,) float64 in metres, increasing, starting at ``d_min``."""
    if int(M) != M or M < 1:
        raise ValueError(f"lid_depths: M must be a positive integer, got {M}")
    if not (np.isfinite(d_min) and np.isfinite(d_max) and 0 < d_min < d_max):
        raise ValueError(f"lid_depths: need 0 < d_min < d_max, got d_min={d_min}, d_max={d_max}")
    j = np.arange(int(M), dtype=np.float64)
    return d_min + (d_max - d_min) * j * (j + 1) / (M * (M + 1))


def vertex_spectrum(K, T_bev_cam, height: int, width: int, d_min: float, d_max: float, M: int) -> np.ndarray:
    """The (H, W, M, 3) float32 vertex spectrum of an (H, W) view, in the BEV frame."""
    T_bev_cam = check_transform(T_bev_cam, "T_bev_cam")
    K_inv = np.linalg.inv(check_intrinsics(K))
    R, t = T_bev_cam[:3, :3], T_bev_cam[:3, 3]
    # The BEV-frame ray of pixel (v, u) is row_dirs[v] + u * col_dir (K^-1 [u, v, 1] rotated by R).
    v = np.arange(height, dtype=np.float64)
    row_dirs = (v[:, None] * (R @ K_inv[:, 1]) + R @ K_inv[:, 2]).astype(np.float32)
    col_dir = (R @ K_inv[:, 0]).astype(np.float32)
    out = np.empty((height, width, int(M), 3), dtype=np.float32)
    depths = lid_depths(d_min, d_max, M).astype(np.float32)
    _kernels.fill_spectrum(row_dirs, col_dir, t.astype(np.float32), depths, out)
    return out
