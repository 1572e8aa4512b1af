"""Top-down BEV images with a pixel-aligned height and vertex map (paper §3.3, Appendix B; docs/geometry.md).

Pixel mapping, for a grid of extent ``E`` metres and ``R x R`` cells of size ``s = E / R`` centred on
the BEV origin: a point (x, y, z) falls in ``col = floor((x + E/2) R / E)``,
``row = floor((E/2 - y) R / E)``, so +x points right and +y points up the image. Points outside the
square or outside ``[z_min, z_max)`` are dropped. Each cell keeps its highest point (its colour, and
its z as the height); a tie in height goes to the larger packed colour ``r << 16 | g << 8 | b``,
so the result does not depend on the order of the points. Empty cells hold RGB 0 and height
NaN. The vertex map is ``(x_c, y_c, height)`` with the cell centre
``x_c = -E/2 + (col + 0.5) s``, ``y_c = E/2 - (row + 0.5) s``, NaN where empty.

Hole filling (``fill``, in cells, 0 by default): after rasterising, each empty cell takes the highest
point among the cells within ``fill`` of it (a square window). Occupied cells keep their own point,
so edges stay where the cameras saw them; only the gaps between sparse samples (a 128² camera seen
from 1 m puts about one point in each 3.6 mm cell) and thin shadows are closed.

(The mapping is computed as ``(x + E/2) * (R / E)``; it equals ``floor((x + E/2) / s)`` everywhere
except within one rounding step of a cell edge.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from dexbev.geometry import _kernels
from dexbev.geometry.camera import CameraView

_Q_MAX = float(2**31 - 1)  # heights are quantised to 31 bits over [z_min, z_max)


@dataclass(frozen=True)
class BevGrid:
    """The BEV raster: ``extent`` metres square, ``resolution`` cells a side, heights in ``[z_min, z_max)``;
    empty cells within ``fill`` cells of a point take the highest such point (0: no filling)."""

    extent: float = 1.5
    resolution: int = 224
    z_min: float = -0.05
    z_max: float = 1.0
    fill: int = 0

    @classmethod
    def from_config(cls, bev) -> BevGrid:
        """The grid of a ``bev`` config section (a mapping with extent, resolution, z_min, z_max, fill)."""
        return cls(
            float(bev["extent"]),
            int(bev["resolution"]),
            float(bev["z_min"]),
            float(bev["z_max"]),
            int(bev.get("fill", 0) or 0),
        )

    def __post_init__(self):
        if not (np.isfinite(self.extent) and self.extent > 0):
            raise ValueError(f"BevGrid: extent must be a positive number of metres, got {self.extent}")
        if int(self.resolution) != self.resolution or self.resolution < 1:
            raise ValueError(f"BevGrid: resolution must be a positive integer, got {self.resolution}")
        if not (np.isfinite(self.z_min) and np.isfinite(self.z_max) and self.z_min < self.z_max):
            raise ValueError(f"BevGrid: need finite z_min < z_max, got [{self.z_min}, {self.z_max})")
        if int(self.fill) != self.fill or not 0 <= self.fill <= 8:
            raise ValueError(f"BevGrid: fill must be an integer number of cells in [0, 8], got {self.fill}")
        object.__setattr__(self, "resolution", int(self.resolution))
        object.__setattr__(self, "fill", int(self.fill))

    @property
    def cell_size(self) -> float:
        return self.extent / self.resolution

    @property
    def _inv_s(self) -> float:
        return self.resolution / self.extent

    @property
    def _q_scale(self) -> float:
        return _Q_MAX / (self.z_max - self.z_min)

    def cell_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) int64 of BEV-frame coordinates; -1 for both where outside the square."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        half, inv_s, res = self.extent / 2, self._inv_s, self.resolution
        fc = (x + half) * inv_s
        fr = (half - y) * inv_s
        inside = (fc >= 0) & (fc < res) & (fr >= 0) & (fr < res)
        row = np.where(inside, np.floor(np.where(inside, fr, 0)), -1).astype(np.int64)
        col = np.where(inside, np.floor(np.where(inside, fc, 0)), -1).astype(np.int64)
        return row, col

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """(x_c (R, R), y_c (R, R)) float32: BEV-frame centre of every cell, indexed [row, col]."""
        idx = np.arange(self.resolution, dtype=np.float64) + 0.5
        xc = -self.extent / 2 + idx * self.cell_size
        yc = self.extent / 2 - idx * self.cell_size
        xc, yc = np.meshgrid(xc, yc, indexing="xy")
        return xc.astype(np.float32), yc.astype(np.float32)


@dataclass(frozen=True, eq=False)
class BevImage:
    """A rasterised BEV image: ``rgb`` (R, R, 3) uint8 and ``height`` (R, R) float32 (NaN where empty)."""

    rgb: np.ndarray
    height: np.ndarray
    grid: BevGrid

    @property
    def occupancy(self) -> np.ndarray:
        """(R, R) bool: cells that received a point."""
        return ~np.isnan(self.height)

    @cached_property
    def vertex(self) -> np.ndarray:
        """(R, R, 3) float32 BEV vertex map ``(x_c, y_c, height)``, NaN where empty."""
        xc, yc = self.grid.cell_centers()
        empty = np.isnan(self.height)
        out = np.stack([xc, yc, self.height], axis=-1)
        out[empty] = np.nan
        return out


def _rasterise(grid: BevGrid, scatter) -> BevImage:
    """Run ``scatter(keys)`` into a fresh z-buffer and decode it into a ``BevImage``."""
    r = grid.resolution
    keys = np.zeros(r * r, dtype=np.int64)
    scatter(keys)
    if grid.fill:
        keys = _kernels.fill_holes(keys, r, grid.fill)
    rgb = np.zeros((r * r, 3), dtype=np.uint8)
    height = np.full(r * r, np.nan, dtype=np.float32)
    _kernels.decode_keys(keys, grid.z_min, 1.0 / grid._q_scale, rgb, height)
    return BevImage(rgb=rgb.reshape(r, r, 3), height=height.reshape(r, r), grid=grid)


def render_bev(points, colors, grid: BevGrid | None = None) -> BevImage:
    """Rasterise BEV-frame points (..., 3) with colours (..., 3) uint8; NaN points are ignored."""
    grid = grid or BevGrid()
    points = np.asarray(points)
    colors = np.asarray(colors)
    if points.shape[-1:] != (3,):
        raise ValueError(f"render_bev: points must have shape (..., 3), got {points.shape}")
    if colors.shape != points.shape or colors.dtype != np.uint8:
        raise ValueError(
            f"render_bev: colors must be uint8 with the points' shape {points.shape}, got {colors.shape} {colors.dtype}"
        )
    if not np.issubdtype(points.dtype, np.floating):
        points = points.astype(np.float64)
    points = np.ascontiguousarray(points.reshape(-1, 3))
    colors = np.ascontiguousarray(colors.reshape(-1, 3))
    return _rasterise(
        grid,
        lambda keys: _kernels.scatter_points(
            points, colors, keys, grid.extent / 2, grid._inv_s, grid.resolution, grid.z_min, grid._q_scale, _Q_MAX
        ),
    )


def _depth_coefficients(view: CameraView, grid: BevGrid):
    """Per-row / per-column affine coefficients of a view's calibration, cached while it is static."""
    return _coefficients_cached(
        view.K.tobytes(), view.T_bev_cam.tobytes(), view.shape[0], grid.extent, grid.resolution, grid.z_min, grid.z_max
    )


@lru_cache(maxsize=256)
def _coefficients_cached(K_bytes, T_bytes, height, extent, resolution, z_min, z_max):
    """Fold K^-1, T_bev_cam and the grid mapping together.

    Pixel (v, u) with depth d has BEV-frame point ``t + d * (R K^-1 [u, v, 1])``; its column, row and
    quantised height are therefore ``const + d * (row_coef[v] + u * col_coef)``.
    """
    grid = BevGrid(extent, resolution, z_min, z_max)
    K_inv = np.linalg.inv(np.frombuffer(K_bytes).reshape(3, 3))
    T = np.frombuffer(T_bytes).reshape(4, 4)
    R, t = T[:3, :3], T[:3, 3]
    v = np.arange(height, dtype=np.float64)
    dir_row = v[:, None] * (R @ K_inv[:, 1]) + R @ K_inv[:, 2]
    half, inv_s, q_scale = grid.extent / 2, grid._inv_s, grid._q_scale
    scale = np.array([inv_s, -inv_s, q_scale])
    const = np.array([(t[0] + half) * inv_s, (half - t[1]) * inv_s, (t[2] - grid.z_min) * q_scale])
    row_coef = np.ascontiguousarray(dir_row * scale, dtype=np.float32)
    col_coef = (R @ K_inv[:, 0] * scale).astype(np.float32)
    const = const.astype(np.float32)
    for a in (row_coef, col_coef, const):
        a.setflags(write=False)
    return row_coef, col_coef, const


def bev_from_views(views: Sequence[CameraView], grid: BevGrid | None = None) -> BevImage:
    """One BEV image over all views with depth, by a fused single pass over each RGB-D image.

    The result equals ``render_bev`` of the concatenated aligned vertex maps up to floating-point
    rounding: the fused pass works in float32, so heights carry an error of about 1e-7 of the z
    range, points that close in height count as a tie, and points within about 1e-5 of a cell
    width from a cell edge may fall on either side.
    """
    grid = grid or BevGrid()
    with_depth = [v for v in views if v.depth is not None]
    if not with_depth:
        raise ValueError("bev_from_views: no view has depth; a BEV image needs at least one depth view")
    coefficients = [_depth_coefficients(view, grid) for view in with_depth]

    def scatter(keys):
        for view, (row_coef, col_coef, const) in zip(with_depth, coefficients):
            _kernels.scatter_depth(view.depth, view.rgb, row_coef, col_coef, const, keys, grid.resolution, _Q_MAX)

    return _rasterise(grid, scatter)


@dataclass(frozen=True)
class BevConsistency:
    """Agreement of two BEV images of one scene: occupancy IoU and height error on shared cells (m)."""

    iou: float
    height_mae: float
    height_p95: float
    cells_a: int
    cells_b: int
    cells_both: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def bev_consistency(a: BevImage, b: BevImage) -> BevConsistency:
    """Occupancy IoU and height error (mean and 95th percentile of |dh| on co-occupied cells)."""
    if a.grid != b.grid:
        raise ValueError(f"bev_consistency: the images use different grids ({a.grid} vs {b.grid})")
    occ_a, occ_b = a.occupancy, b.occupancy
    both = occ_a & occ_b
    union = int((occ_a | occ_b).sum())
    n_both = int(both.sum())
    dh = np.abs(a.height[both].astype(np.float64) - b.height[both])
    return BevConsistency(
        iou=n_both / union if union else float("nan"),
        height_mae=float(dh.mean()) if n_both else float("nan"),
        height_p95=float(np.percentile(dh, 95)) if n_both else float("nan"),
        cells_a=int(occ_a.sum()),
        cells_b=int(occ_b.sum()),
        cells_both=n_both,
    )
