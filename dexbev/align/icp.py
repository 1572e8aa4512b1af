"""ICP refinement of camera extrinsics between overlapping views (open3d, point-to-plane).

Each refined camera's cloud (in the BEV frame, through its current ``T_bev_cam``) is registered
to the reference camera's cloud, coarse to fine. The correction ``T_corr`` (``p -> T_corr p`` in
the BEV frame) updates the pose as ``T_bev_cam <- T_corr @ T_bev_cam``, and it is applied only
when the fitness measured at ``evaluate_distance`` improves. Every result is recorded.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from dexbev.geometry.camera import aligned_vertex_map


@dataclass
class IcpResult:
    camera: str
    reference: str
    fitness_before: float
    rmse_before: float
    fitness_after: float
    rmse_after: float
    applied: bool
    translation_m: float  # size of the correction
    rotation_deg: float
    T_correction: list  # 4x4, row-major nested list (JSON-friendly)
    points: int  # source points after downsampling

    def to_dict(self) -> dict:
        return asdict(self)


def cloud_in_bev(depths, K, T_bev_cam, box: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(N, 3) finite points of one or more depth maps in the BEV frame, optionally cropped to a box."""
    pts = np.concatenate([aligned_vertex_map(d, K, T_bev_cam).reshape(-1, 3) for d in depths])
    pts = pts[np.isfinite(pts).all(axis=1)]
    if box is not None:
        lo, hi = box
        pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
    return pts


def _o3d_cloud(points: np.ndarray, voxel: float, normal_radius: float):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    if voxel > 0:
        cloud = cloud.voxel_down_sample(voxel)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius, max_nn=30))
    return cloud


def register(
    source_points: np.ndarray,
    target_points: np.ndarray,
    voxel_size: float = 0.004,
    normal_radius: float = 0.02,
    max_distance=(0.06, 0.02, 0.006, 0.003),
    max_iterations: int = 60,
    evaluate_distance: float = 0.006,
) -> tuple[np.ndarray, tuple[float, float], tuple[float, float], int]:
    """Point-to-plane ICP of source onto target; returns ``T_corr``, (fitness, rmse) before and after, and N."""
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = _o3d_cloud(source_points, voxel_size, normal_radius)
    dst = _o3d_cloud(target_points, voxel_size, normal_radius)
    before = reg.evaluate_registration(src, dst, evaluate_distance, np.eye(4))
    T = np.eye(4)
    for dist in max_distance:
        result = reg.registration_icp(
            src,
            dst,
            dist,
            T,
            reg.TransformationEstimationPointToPlane(),
            reg.ICPConvergenceCriteria(relative_fitness=1e-7, relative_rmse=1e-7, max_iteration=max_iterations),
        )
        T = np.asarray(result.transformation)
    after = reg.evaluate_registration(src, dst, evaluate_distance, T)
    return T, (before.fitness, before.inlier_rmse), (after.fitness, after.inlier_rmse), len(src.points)


def refine_extrinsics(views: dict, reference: str, cameras: list[str], cfg, box=None) -> dict[str, IcpResult]:
    """Refine ``cameras`` against ``reference``. ``views`` maps name -> (depth list, K, T_bev_cam)."""
    if reference not in views:
        raise ValueError(f"ICP reference camera '{reference}' has no depth view; views with depth: {sorted(views)}")
    target = cloud_in_bev(*views[reference], box=box)
    results = {}
    for cam in cameras:
        source = cloud_in_bev(*views[cam], box=box)
        if len(source) < 100 or len(target) < 100:
            raise ValueError(
                f"ICP: too few points to register '{cam}' to '{reference}' ({len(source)} and {len(target)})"
            )
        T, before, after, n = register(
            source,
            target,
            cfg.voxel_size,
            cfg.normal_radius,
            tuple(cfg.max_distance),
            cfg.max_iterations,
            cfg.evaluate_distance,
        )
        applied = after[0] > before[0]
        results[cam] = IcpResult(
            camera=cam,
            reference=reference,
            fitness_before=before[0],
            rmse_before=before[1],
            fitness_after=after[0],
            rmse_after=after[1],
            applied=bool(applied),
            translation_m=float(np.linalg.norm(T[:3, 3])),
            rotation_deg=float(np.rad2deg(Rotation.from_matrix(T[:3, :3]).magnitude())),
            T_correction=(T if applied else np.eye(4)).tolist(),
            points=n,
        )
    return results
