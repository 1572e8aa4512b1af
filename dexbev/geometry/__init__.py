"""The 3D geometry core: SE(3), cameras, aligned vertex maps, vertex spectra and BEV images.

Conventions (frames, units, pixel mapping, quaternion order) are docs/design.md#conventions; every name here
follows them and later stages import them from here.
"""

from dexbev.geometry.bev import BevConsistency, BevGrid, BevImage, bev_consistency, bev_from_views, render_bev
from dexbev.geometry.camera import (
    CameraView,
    aligned_vertex_map,
    backproject,
    check_depth,
    check_intrinsics,
    look_at,
    pixel_rays,
    scale_intrinsics,
)
from dexbev.geometry.se3 import (
    check_quaternion,
    check_transform,
    compose,
    invert_transform,
    make_transform,
    matrix_to_quat,
    matrix_to_rot6d,
    pose_to_transform,
    poses_to_transforms,
    quat_to_matrix,
    rot6d_to_matrix,
    transform_points,
    transform_to_pose,
    transforms_to_poses,
)
from dexbev.geometry.spectrum import lid_depths, vertex_spectrum

__all__ = [
    "BevConsistency",
    "BevGrid",
    "BevImage",
    "CameraView",
    "aligned_vertex_map",
    "backproject",
    "bev_consistency",
    "bev_from_views",
    "check_depth",
    "check_intrinsics",
    "check_quaternion",
    "check_transform",
    "compose",
    "invert_transform",
    "lid_depths",
    "look_at",
    "make_transform",
    "matrix_to_quat",
    "matrix_to_rot6d",
    "pixel_rays",
    "pose_to_transform",
    "poses_to_transforms",
    "quat_to_matrix",
    "render_bev",
    "rot6d_to_matrix",
    "scale_intrinsics",
    "transform_points",
    "transform_to_pose",
    "transforms_to_poses",
    "vertex_spectrum",
]
