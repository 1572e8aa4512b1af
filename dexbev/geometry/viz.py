"""Pictures people look at: BEV images, height maps, vertex maps, and an overview sheet (PNG)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from dexbev.geometry.bev import BevGrid, BevImage
from dexbev.io import atomic_path


def save_png(path, image: np.ndarray) -> Path:
    """Write an (H, W, 3) or (H, W) uint8 image atomically."""
    with atomic_path(path) as tmp:
        Image.fromarray(np.ascontiguousarray(image)).save(tmp, format="PNG")
    return Path(path)


def colorize(values: np.ndarray, vmin: float, vmax: float, cmap: str = "viridis") -> np.ndarray:
    """Map a float image to RGB uint8 with a matplotlib colormap; NaN becomes black."""
    from matplotlib import colormaps

    scaled = np.clip((values - vmin) / (vmax - vmin), 0.0, 1.0)
    rgb = (colormaps[cmap](np.nan_to_num(scaled))[..., :3] * 255).astype(np.uint8)
    rgb[np.isnan(values)] = 0
    return rgb


#: How pictures show a BEV cell no camera saw (not black: a black cell is a black thing), and the robot layer.
UNOBSERVED_COLOUR = (0.45, 0.3, 0.55)
ROBOT_COLOUR = (1.0, 0.55, 0.1)


def bev_picture(bev: BevImage, robot_top: np.ndarray | None = None) -> np.ndarray:
    """(R, R, 3) float in [0, 1]: the BEV's RGB where a camera saw the cell, purple where none did, and the robot
    layer (``robot_top``, NaN where no robot) blended in orange."""
    out = bev.rgb.astype(np.float64) / 255.0
    out[~bev.occupancy] = UNOBSERVED_COLOUR
    if robot_top is not None:
        robot = ~np.isnan(robot_top)
        out[robot] = 0.4 * out[robot] + 0.6 * np.array(ROBOT_COLOUR)
    return out


def height_range(bev: BevImage) -> tuple[float, float]:
    """Colour range of a height map: from z_min to the highest occupied cell (so low objects show)."""
    top = float(np.nanmax(bev.height)) if bev.occupancy.any() else bev.grid.z_max
    return bev.grid.z_min, max(top, bev.grid.z_min + 1e-3)


def height_image(bev: BevImage) -> np.ndarray:
    """The BEV height map coloured from z_min to its highest cell; empty cells black."""
    return colorize(bev.height, *height_range(bev))


def vertex_image(vertex: np.ndarray, grid: BevGrid) -> np.ndarray:
    """A vertex map (H, W, 3) as RGB: x, y over the BEV square and z over [z_min, z_max); NaN black."""
    half = grid.extent / 2
    lo = np.array([-half, -half, grid.z_min], dtype=np.float32)
    hi = np.array([half, half, grid.z_max], dtype=np.float32)
    scaled = np.clip((vertex - lo) / (hi - lo), 0.0, 1.0)
    rgb = (np.nan_to_num(scaled) * 255).astype(np.uint8)
    rgb[np.isnan(vertex).any(axis=-1)] = 0
    return rgb


def overview_sheet(path, cameras: Sequence[tuple[str, np.ndarray, np.ndarray]], bev: BevImage, title: str = "") -> Path:
    """One PNG: each camera's RGB above its aligned vertex map, then the BEV image and height map.

    ``cameras`` holds (name, rgb, vertex map in the BEV frame).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(cameras)
    fig, axes = plt.subplots(2, n + 1, figsize=(3.2 * (n + 1), 5.6), squeeze=False)
    for i, (name, rgb, vertex) in enumerate(cameras):
        axes[0, i].imshow(rgb)
        axes[0, i].set_title(f"{name}: RGB", fontsize=9)
        axes[1, i].imshow(vertex_image(vertex, bev.grid))
        axes[1, i].set_title(f"{name}: aligned vertex map", fontsize=9)
    half = bev.grid.extent / 2
    extent = (-half, half, -half, half)
    axes[0, n].imshow(bev.rgb, extent=extent)
    axes[0, n].set_title("BEV image", fontsize=9)
    vmin, vmax = height_range(bev)
    im = axes[1, n].imshow(bev.height, extent=extent, cmap="viridis", vmin=vmin, vmax=vmax)
    axes[1, n].set_title("BEV height (m)", fontsize=9)
    fig.colorbar(im, ax=axes[1, n], fraction=0.046, pad=0.04)
    for ax in axes[:, :n].ravel():
        ax.set_axis_off()
    for ax in axes[:, n]:
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return Path(path)
