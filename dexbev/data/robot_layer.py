"""The BEV as the paper means it: the robot drawn from its registered model, the cameras' points without it.

A camera sees the robot from its own side, so the robot's points, and the shadow they cast on the BEV, change
with every camera. What does not change is the robot itself: its model at the current joint state (forward
kinematics, ``Robot.surface``) placed in the BEV frame by ``T_bev_base``. So a scene BEV is built in two parts:

* **the scene layer**: each depth camera's points without the robot's own pixels. The robot's mask per camera
  is its surface rendered into that camera (``dexbev.geometry.mesh.mesh_depth``, needing only ``K`` and
  ``T_bev_cam``): a pixel is the robot's where the model covers it (grown by ``margin_px``, for a calibration's
  error) and the measured depth agrees with the model's depths there (within ``tolerance``), or nothing was
  measured. So a cube held in front of the fingers, and the table seen past a finger's edge, stay in the scene.
* **the robot layer**: the surface's highest and lowest point over each BEV cell (``mesh_bev``), the same
  whichever cameras look at it. Views without depth contribute no points, so they need no mask; the robot
  layer needs no camera at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dexbev.geometry import BevGrid, BevImage, CameraView, bev_from_views, invert_transform
from dexbev.geometry.mesh import mesh_bev, mesh_depth, move_mesh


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
    """(H, W) bool: the pixels of a depth image that show the robot, given the robot's rendered depth there.

    A pixel is the robot's where the model covers it (grown by ``margin_px``) and the measured depth lies within
    the tolerance of the model's depths around it, or nothing was measured. A pixel the model covers but where the
    camera sees past it (the table beside a finger, where the model's silhouette is a pixel too wide) stays in the
    scene, and so does anything in front of the robot (a cube held before the fingers)."""
    d = np.asarray(depth, np.float32)
    near, far = (
        _window(np.where(robot_depth > 0, robot_depth, np.inf), masking.margin_px, np.minimum),
        _window(np.where(robot_depth > 0, robot_depth, -np.inf), masking.margin_px, np.maximum),
    )
    covered = np.isfinite(near)
    measured = np.isfinite(d) & (d > 0)
    tol = np.maximum(masking.tolerance_m, masking.tolerance_frac * np.where(measured, d, 0.0))
    with np.errstate(invalid="ignore"):
        on_surface = (d >= near - tol) & (d <= far + tol)
    return covered & (~measured | on_surface)


def _window(a: np.ndarray, px: int, reduce) -> np.ndarray:
    """``reduce`` (np.minimum or np.maximum) over each pixel's (2 px + 1)² neighbourhood; edges see fewer pixels.
    A square's extreme is the extreme of its rows' extremes, so rows first, then columns: 4 px passes, not
    (2 px + 1)²."""
    if px <= 0:
        return a
    rows = a.copy()
    for d in range(1, px + 1):
        reduce(rows[:, d:], a[:, :-d], out=rows[:, d:])
        reduce(rows[:, :-d], a[:, d:], out=rows[:, :-d])
    out = rows.copy()
    for d in range(1, px + 1):
        reduce(out[d:], rows[:-d], out=out[d:])
        reduce(out[:-d], rows[d:], out=out[:-d])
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
    top, bottom = mesh_bev(move_mesh(vertices, T_bev_base), faces, grid)
    return SceneBev(_scene_image(masked, grid), top, bottom)


def _scene_image(views: Sequence[CameraView], grid: BevGrid) -> BevImage:
    """The BEV image of the depth views; without any, an image no camera observed."""
    if any(v.depth is not None for v in views):
        return bev_from_views(views, grid)
    r = grid.resolution
    return BevImage(np.zeros((r, r, 3), np.uint8), np.full((r, r), np.nan, np.float32), grid)


def view_agreement(store, grid: BevGrid, robot=None, min_cells: int = 50) -> list[dict]:
    """Per episode (its first frame) and pair of depth cameras, how far the BEV heights of the two views alone differ
    where both see the scene: a calibration check. With the ``robot`` (a ``dexbev.robots.Robot``) and the store's
    joints, each view's robot pixels are left out first, as the BEV cache leaves them out: a camera sees the robot
    from its own side (a wrist camera its fingers, a third-person camera the arm above them), so the robot's heights
    differ by viewpoint, not by calibration (on `sim_lift_ur5e`: 1.89 cm with the robot, 0.02 cm without)."""
    from itertools import combinations

    from dexbev.geometry import bev_consistency

    pairs = []
    for ep in store:
        views = {
            name: CameraView(c.rgb[0], c.depth[0], c.K[0], c.T_ref_cam[0], name)
            for name, c in ep.cameras.items()
            if c.depth is not None
        }
        masked = robot is not None and ep.joint_positions is not None
        surface = robot.surface(ep.joint_positions[0], ep.gripper[0]) if masked else None
        base = ep.T_ref_base[0] if ep.T_ref_base is not None else np.eye(4)
        bevs = {name: scene_bev([v], grid, surface, base).image for name, v in views.items()}
        for a, b in combinations(sorted(bevs), 2):
            r = bev_consistency(bevs[a], bevs[b])
            if r.cells_both >= min_cells:
                pairs.append(
                    {
                        "episode": ep.index,
                        "views": f"{a}/{b}",
                        "robot_left_out": masked,
                        "cells_both": r.cells_both,
                        "height_mae_m": r.height_mae,
                        "iou": r.iou,
                    }
                )
    return pairs
