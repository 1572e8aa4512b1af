"""The BEV frame of an episode, and the table-top RoI (docs/geometry.md, Conventions: z up, origin at the robot base
or at the bottom centre of the RoI cube).

The world frame of a dataset must have z up (against gravity), as MuJoCo's and ROS's ``map`` /
``world`` frames do. ``robot_base`` puts the origin at the base with the base's heading; a base
tilted by a few degrees still gives a gravity-aligned BEV frame. ``roi_bottom_center`` puts it at
the centre of the RoI's bottom face; the RoI is configured (``bev.roi``) or suggested from the
data by ``suggest_roi``.
"""

from __future__ import annotations

import numpy as np

from dexbev.geometry.se3 import invert_transform, make_transform, transform_points


def heading_frame(T_world_x: np.ndarray) -> np.ndarray:
    """A gravity-aligned frame at ``T_world_x``'s origin whose x axis is its x axis projected on the floor."""
    x = T_world_x[:3, 0].copy()
    x[2] = 0.0
    if np.linalg.norm(x) < 1e-6:  # x points straight up or down: take the heading from y instead
        y = T_world_x[:3, 1].copy()
        y[2] = 0.0
        x = np.cross(y, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, 1.0])
    return make_transform(np.column_stack([x, np.cross(z, x), z]), T_world_x[:3, 3])


def roi_frame(roi) -> np.ndarray:
    """``T_world_bev`` at the bottom centre of an RoI ``{center, size, yaw_deg}`` (world frame)."""
    c = np.asarray(roi["center"], np.float64)
    size = np.asarray(roi["size"], np.float64)
    yaw = np.deg2rad(float(roi.get("yaw_deg", 0.0) or 0.0))
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    return make_transform(R, c - np.array([0.0, 0.0, size[2] / 2.0]))


def roi_box_in_bev(roi, T_world_bev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The RoI as an (lo, hi) box in the BEV frame (exact when the BEV frame is the RoI's own)."""

    c, size = np.asarray(roi["center"], np.float64), np.asarray(roi["size"], np.float64)
    corners = c + (np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * size / 2.0)
    pts = transform_points(invert_transform(T_world_bev), corners)
    return pts.min(axis=0), pts.max(axis=0)


def bev_square_box(bev) -> tuple[np.ndarray, np.ndarray]:
    """The BEV raster's volume as an (lo, hi) box in the BEV frame."""
    half = float(bev.extent) / 2.0
    return np.array([-half, -half, float(bev.z_min)]), np.array([half, half, float(bev.z_max)])


def suggest_roi(
    points_world: np.ndarray,
    distance: float = 0.01,
    min_height: float = 0.01,
    max_height: float = 0.4,
    margin: float = 0.05,
    seed: int = 0,
) -> dict:
    """Suggest an RoI from a world-frame cloud: RANSAC table plane (open3d), then the extent of what stands on it.

    Returns ``{center, size, yaw_deg, plane, table_points, object_points}``. The objects are the
    points between ``min_height`` and ``max_height`` above the plane and over the table's xy
    extent; the RoI is their 2-98th percentile box plus ``margin``, from the table up.
    """
    import open3d as o3d

    pts = points_world[np.isfinite(points_world).all(axis=1)]
    if len(pts) < 100:
        raise ValueError(f"suggest_roi: only {len(pts)} valid points; need a view of the table")
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    plane, inliers = cloud.segment_plane(distance_threshold=distance, ransac_n=3, num_iterations=500)
    a, b, c, d = plane
    if c < 0:
        a, b, c, d = -a, -b, -c, -d
    tilt = np.rad2deg(np.arccos(min(1.0, c / np.linalg.norm([a, b, c]))))
    if tilt > 10.0:
        raise ValueError(
            f"suggest_roi: the dominant plane is tilted {tilt:.1f} deg from horizontal; is the world frame z-up?"
        )
    table = pts[inliers]
    height = (pts @ np.array([a, b, c]) + d) / np.linalg.norm([a, b, c])
    lo_xy, hi_xy = table[:, :2].min(axis=0), table[:, :2].max(axis=0)
    over = np.all((pts[:, :2] >= lo_xy) & (pts[:, :2] <= hi_xy), axis=1)
    objects = pts[over & (height > min_height) & (height < max_height)]
    if len(objects) < 20:
        raise ValueError("suggest_roi: nothing stands on the table plane; configure bev.roi by hand")
    lo = np.percentile(objects[:, :2], 2, axis=0) - margin
    hi = np.percentile(objects[:, :2], 98, axis=0) + margin
    top = float(np.percentile(height[over & (height > min_height) & (height < max_height)], 98)) + margin
    cxy = (lo + hi) / 2.0
    table_z = float(-(a * cxy[0] + b * cxy[1] + d) / c)
    return {
        "center": [float(cxy[0]), float(cxy[1]), table_z + top / 2.0],
        "size": [float(hi[0] - lo[0]), float(hi[1] - lo[1]), top],
        "yaw_deg": 0.0,
        "plane": [float(a), float(b), float(c), float(d)],
        "table_points": int(len(table)),
        "object_points": int(len(objects)),
    }
