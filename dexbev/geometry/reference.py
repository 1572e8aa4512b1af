"""Plain vectorised-numpy BEV rasteriser: the readable statement of the rules in docs/design.md#conventions.

Tests check the fused numba kernels against it, and ``benchmarks/geometry.py`` reports the kernels'
speed-up over it. It sorts instead of z-buffering, so it shares no code path with the kernels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dexbev.geometry.bev import BevGrid, BevImage
from dexbev.geometry.camera import CameraView, aligned_vertex_map


def render_bev_reference(points, colors, grid: BevGrid) -> BevImage:
    """Highest point per cell by a lexicographic sort on (cell, z, packed colour)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    c = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    half, res = grid.extent / 2, grid.resolution
    col = np.floor((p[:, 0] + half) * (res / grid.extent))
    row = np.floor((half - p[:, 1]) * (res / grid.extent))
    keep = (col >= 0) & (col < res) & (row >= 0) & (row < res) & (p[:, 2] >= grid.z_min) & (p[:, 2] < grid.z_max)
    index = np.flatnonzero(keep)
    cell = (row[keep] * res + col[keep]).astype(np.int64)
    z = p[keep, 2]
    packed = (c[keep, 0].astype(np.int64) << 16) | (c[keep, 1].astype(np.int64) << 8) | c[keep, 2]
    order = np.lexsort((packed, z, cell))
    cell_sorted = cell[order]
    last_of_cell = np.r_[cell_sorted[1:] != cell_sorted[:-1], True]
    winner = index[order[last_of_cell]]
    rgb = np.zeros((res * res, 3), np.uint8)
    height = np.full(res * res, np.nan, np.float32)
    rgb[cell_sorted[last_of_cell]] = c[winner]
    height[cell_sorted[last_of_cell]] = p[winner, 2]
    return BevImage(rgb=rgb.reshape(res, res, 3), height=height.reshape(res, res), grid=grid)


def bev_from_views_reference(views: Sequence[CameraView], grid: BevGrid) -> BevImage:
    """Aligned vertex maps of all depth views, concatenated in order, then rasterised."""
    views = [v for v in views if v.depth is not None]
    points = np.concatenate([aligned_vertex_map(v.depth, v.K, v.T_bev_cam).reshape(-1, 3) for v in views])
    colors = np.concatenate([v.rgb.reshape(-1, 3) for v in views])
    return render_bev_reference(points, colors, grid)
