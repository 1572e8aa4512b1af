"""The BEV as the paper means it: the robot drawn from its registered model, the cameras' points without it.

A camera sees the robot from its own side, so the robot's points, and the shadow they cast on the BEV, change
with every camera. What does not change is the robot itself: its model at the current joint state (forward
kinematics, ``Robot.surface``) placed in the BEV frame by ``T_bev_base``. So a scene BEV is built in two parts:

* **the scene layer**: each depth camera's points without the robot's own pixels. The robot's mask per camera
  is its surface rendered into that camera (``dexbev.geometry.mesh.mesh_depth``, needing only ``K`` and
  ``T_bev_cam``): a pixel is the robot's where the measured depth reaches the robot's surface (within
  ``tolerance``) or nothing was measured, so a cube held in front of the fingers stays in the scene. The mask
  grows by ``margin_px`` to take the mixed pixels at its edge and a calibration's error with it.
* **the robot layer**: the surface's highest and lowest point over each BEV cell (``mesh_bev``), the same
  whichever cameras look at it. Views without depth contribute no points, so they need no mask; the robot
  layer needs no camera at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dexbev.geometry import BevGrid, BevImage, CameraView, bev_from_views, invert_transform
from dexbev.geometry.mesh import mesh_bev, mesh_depth


@dataclass(frozen=True)
class RobotMasking:
    """How robot pixels are told from scene pixels: depth ``tolerance`` (m, and a fraction of the depth) and
    the mask's growth ``margin_px``."""

    tolerance_m: float = 0.01
    tolerance_frac: float = 0.02
    margin_px: int = 1


DEFAULT_MASKING = RobotMasking()


@dataclass(frozen=True, eq=False)
class SceneBev:
    """A BEV image of the scene without the robot (``image``), and the robot layer: ``robot_top`` /
    ``robot_bottom`` (R, R) float32 heights of the robot's surface over each cell, NaN where it is absent."""

    image: BevImage
    robot_top: np.ndarray | None = None
    robot_bottom: np.ndarray | None = None

    @property
    def observed(self) -> np.ndarray:
        """(R, R) bool: cells some camera saw (a scene point landed there)."""
        return self.image.occupancy

    def robot_slab(self) -> np.ndarray:
        """(R, R, 2) float16 ``[top, bottom]`` as the cache stores it."""
        return np.stack([self.robot_top, self.robot_bottom], axis=-1).astype(np.float16)


def robot_mask(depth: np.ndarray, robot_depth: np.ndarray, masking: RobotMasking = DEFAULT_MASKING) -> np.ndarray:
    """(H, W) bool: the pixels of a depth image that show the robot, given the robot's rendered depth there."""
    d = np.asarray(depth, np.float32)
    on_robot = robot_depth > 0
    measured = np.isfinite(d) & (d > 0)
    tol = np.maximum(masking.tolerance_m, masking.tolerance_frac * np.where(measured, d, 0.0))
    mask = on_robot & (~measured | (d >= robot_depth - tol))
    return _grow(mask, masking.margin_px)


def _grow(mask: np.ndarray, px: int) -> np.ndarray:
    if px <= 0 or not mask.any():
        return mask
    out = mask.copy()
    for dy in range(-px, px + 1):
        for dx in range(-px, px + 1):
            shifted = np.zeros_like(mask)
            ys = slice(max(0, dy), mask.shape[0] + min(0, dy))
            yd = slice(max(0, -dy), mask.shape[0] + min(0, -dy))
            xs = slice(max(0, dx), mask.shape[1] + min(0, dx))
            xd = slice(max(0, -dx), mask.shape[1] + min(0, -dx))
            shifted[yd, xd] = mask[ys, xs]
            out |= shifted
    return out


def scene_bev(
    views: Sequence[CameraView],
    grid: BevGrid,
    robot_surface: tuple[np.ndarray, np.ndarray] | None = None,
    T_bev_base: np.ndarray | None = None,
    masking: RobotMasking = DEFAULT_MASKING,
) -> SceneBev:
    """The scene BEV of calibrated views (``T_bev_cam``); with the robot's surface (``Robot.surface``: a mesh in
    the base frame) and ``T_bev_base``, its pixels are left out of every depth view and it is drawn as the robot
    layer."""
    if robot_surface is None:
        return SceneBev(_scene_image(views, grid))
    T_bev_base = np.asarray(T_bev_base, dtype=np.float64)
    vertices, faces = robot_surface
    masked = []
    for view in views:
        if view.depth is None:
            masked.append(view)
            continue
        T_cam_base = invert_transform(view.T_bev_cam) @ T_bev_base
        mask = robot_mask(view.depth, mesh_depth(vertices, faces, view.K, T_cam_base, view.shape), masking)
        masked.append(CameraView(view.rgb, np.where(mask, 0.0, view.depth), view.K, view.T_bev_cam, view.name))
    top, bottom = mesh_bev(vertices @ T_bev_base[:3, :3].T + T_bev_base[:3, 3], faces, grid)
    return SceneBev(_scene_image(masked, grid), top, bottom)


def _scene_image(views: Sequence[CameraView], grid: BevGrid) -> BevImage:
    """The BEV image of the depth views; without any, an image no camera observed."""
    if any(v.depth is not None for v in views):
        return bev_from_views(views, grid)
    r = grid.resolution
    return BevImage(np.zeros((r, r, 3), np.uint8), np.full((r, r), np.nan, np.float32), grid)
