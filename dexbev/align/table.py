"""The table as a camera sees it: its top plane fitted to a depth cloud (open3d's RANSAC, refined by least squares on
the inliers), and a BEV frame that follows it.

``plane_frame`` moves a reference frame (a configured RoI's bottom centre, ``roi_frame``) onto the observed plane:
its origin drops along world z onto the plane and its z axis turns to the plane's normal, x kept as near the
reference's as the plane allows. The table's height and tilt then vanish from the BEV frame: its top is z = 0 and
flat in every episode, as the paper's RoI frame intends, and a real robot needs no simulator to know where the table
is. The table's slide and turn in its own plane are not taken out (they move the objects as their placement does).
"""

from __future__ import annotations

import numpy as np

from dexbev.geometry.se3 import make_transform

#: The most a table top may be tilted from world-level; a steeper plane is a wall, a bin's side or the robot.
MAX_TABLE_TILT_DEG = 60.0


def fit_plane(
    points: np.ndarray, distance: float = 0.005, seed: int = 0, max_tilt_deg: float | None = None, tries: int = 4
) -> tuple[np.ndarray, float, np.ndarray]:
    """The dominant plane of an (N, 3) cloud: ``(n, d, inliers)`` with ``n . p + d = 0`` for its points, ``n`` a unit
    normal pointing up (+z), and the inlier mask. RANSAC finds it; a least-squares fit to its inliers (within
    ``distance``) refines it. With ``max_tilt_deg``, a plane tilted more than that from level (a camera that sees
    more of a bin's wall than of the table) is taken out of the cloud and the next is sought, up to ``tries``
    planes: the result is the dominant plane of those level enough."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) < 100:
        raise ValueError(f"fit_plane: only {len(pts)} valid points; the camera must see the table")
    left = np.ones(len(pts), bool)  # the points no steeper plane has taken
    tilts = []
    for _ in range(tries if max_tilt_deg is not None else 1):
        if left.sum() < 100:
            break
        n, d = _dominant_plane(pts[left], distance, seed)
        inliers = np.abs(pts @ n + d) < distance
        tilt = float(np.degrees(np.arccos(np.clip(n[2], -1.0, 1.0))))
        if max_tilt_deg is None or tilt <= max_tilt_deg:
            return n, d, inliers
        tilts.append(f"{tilt:.0f} deg ({int((inliers & left).sum())} points)")
        left &= ~inliers
    raise ValueError(
        f"fit_plane: no plane within {max_tilt_deg:g} deg of level; the camera sees planes tilted {', '.join(tilts)}"
    )


def _dominant_plane(pts: np.ndarray, distance: float, seed: int) -> tuple[np.ndarray, float]:
    import open3d as o3d

    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    (a, b, c, d), _ = cloud.segment_plane(distance_threshold=distance, ransac_n=3, num_iterations=1000)
    n = np.array([a, b, c]) / np.linalg.norm([a, b, c])
    d = d / np.linalg.norm([a, b, c])
    inliers = np.abs(pts @ n + d) < distance
    centre = pts[inliers].mean(axis=0)
    n = np.linalg.svd(pts[inliers] - centre, full_matrices=False)[2][2]  # the direction of least spread
    if n[2] < 0:
        n = -n
    return n, float(-n @ centre)


def plane_frame(T_world_ref: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """``T_world_ref`` moved onto the plane ``normal . p + offset = 0``: its origin dropped along world z onto it,
    its z axis the normal, its x axis the reference's projected into the plane."""
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    if n[2] < np.cos(np.radians(MAX_TABLE_TILT_DEG)):
        raise ValueError(f"plane_frame: the plane is tilted {np.degrees(np.arccos(n[2])):.0f} deg; not a table top")
    o = T_world_ref[:3, 3].astype(np.float64).copy()
    o[2] = -(offset + n[0] * o[0] + n[1] * o[1]) / n[2]
    x = T_world_ref[:3, 0] - (T_world_ref[:3, 0] @ n) * n
    x /= np.linalg.norm(x)
    return make_transform(np.column_stack([x, np.cross(n, x), n]), o)


def table_points(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, roi: dict, margin: float = 0.2):
    """A depth map's points in the world frame, cropped to the RoI's footprint and ``margin`` around its bottom face
    (the floor and the robot's upper links out of the fit)."""
    from dexbev.geometry import aligned_vertex_map

    points = aligned_vertex_map(np.asarray(depth, np.float32), K, T_world_cam).reshape(-1, 3)
    centre, size = np.asarray(roi["center"], np.float64), np.asarray(roi["size"], np.float64)
    lo = centre - size / 2 - margin
    hi = np.r_[centre[:2] + size[:2] / 2 + margin, centre[2] - size[2] / 2 + margin]
    with np.errstate(invalid="ignore"):
        return points[np.all((points >= lo) & (points <= hi), axis=1)]


def table_frame(points_world: np.ndarray, T_world_ref: np.ndarray, distance: float = 0.005) -> np.ndarray:
    """The BEV frame that follows the table: ``plane_frame`` on the dominant level plane of a world-frame cloud."""
    normal, offset, _ = fit_plane(points_world, distance, max_tilt_deg=MAX_TABLE_TILT_DEG)
    return plane_frame(T_world_ref, normal, offset)
