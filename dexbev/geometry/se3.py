"""Rigid transforms, quaternions and the 6D rotation (docs/design.md#conventions).

* ``T_a_b`` is a 4x4 homogeneous matrix mapping points from frame b into frame a: ``p_a = T_a_b @ p_b``.
* Quaternions are ``[x, y, z, w]`` (scalar last, as scipy and ROS) and unit norm; ``q`` and ``-q``
  are the same rotation.
* The 6D rotation is the first two columns of R, flattened column-major
  ``[r11, r21, r31, r12, r22, r32]``, mapped back to R by Gram-Schmidt.

Every validator takes a ``name`` that ends up in the error message, so callers can say where the
bad value came from (``"episode 3 frame 17 T_world_cam"``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: Largest accepted deviation of ``R^T R`` from identity, and of ``det R`` from 1.
RIGID_TOL = 1e-4
#: Largest accepted deviation of a quaternion's norm from 1.
QUAT_NORM_TOL = 1e-3


_EYE3 = np.eye(3)


def check_transform(T, name: str = "T", tol: float = RIGID_TOL) -> np.ndarray:
    """Validate a rigid 4x4 transform and return it as float64.

    Raises ``ValueError`` naming ``name`` when the shape is not 4x4, any entry is not finite, the
    bottom row is not ``[0, 0, 0, 1]``, or the rotation block is not orthonormal with det +1.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name}: transform contains NaN or inf:\n{T}")
    if np.abs(T[3] - (0.0, 0.0, 0.0, 1.0)).max() > tol:
        raise ValueError(f"{name}: bottom row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    ortho_err = np.abs(R.T @ R - _EYE3).max()
    if ortho_err > tol:
        raise ValueError(f"{name}: rotation block is not orthonormal (max |R^T R - I| = {ortho_err:.3g} > {tol:g})")
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()  # the 3x3 determinant in closed form: called per frame and request
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if abs(det - 1.0) > tol:
        raise ValueError(f"{name}: rotation block has det {det:.6f}, expected +1 (a reflection?)")
    return T


def make_transform(R=None, t=None) -> np.ndarray:
    """Build ``T`` from a 3x3 rotation (identity if None) and a translation (zero if None)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def invert_transform(T_a_b, name: str = "T") -> np.ndarray:
    """``T_b_a`` from ``T_a_b``, in closed form (R^T, -R^T t)."""
    T_a_b = check_transform(T_a_b, name)
    R, t = T_a_b[:3, :3], T_a_b[:3, 3]
    return make_transform(R.T, -R.T @ t)


def compose(*transforms) -> np.ndarray:
    """``compose(T_a_b, T_b_c, ...)`` is ``T_a_b @ T_b_c @ ...`` (validated)."""
    if not transforms:
        raise ValueError("compose: needs at least one transform")
    out = check_transform(transforms[0], "compose argument 0")
    for i, T in enumerate(transforms[1:], start=1):
        out = out @ check_transform(T, f"compose argument {i}")
    return out


def transform_points(T_a_b, points_b) -> np.ndarray:
    """Apply ``T_a_b`` to points of shape (..., 3); NaN points stay NaN."""
    T_a_b = check_transform(T_a_b)
    p = np.asarray(points_b, dtype=np.float64)
    return p @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def check_quaternion(q, name: str = "q", tol: float = QUAT_NORM_TOL) -> np.ndarray:
    """Validate ``[x, y, z, w]`` quaternions of shape (..., 4); return them normalised (float64)."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"{name}: expected quaternions [x, y, z, w] of shape (..., 4), got {q.shape}")
    if not np.all(np.isfinite(q)):
        bad = np.argwhere(~np.isfinite(q).all(axis=-1))
        raise ValueError(f"{name}: quaternion contains NaN or inf at index {tuple(bad[0])}")
    norm = np.linalg.norm(q, axis=-1)
    bad = np.abs(norm - 1.0) > tol
    if np.any(bad):
        first = tuple(np.argwhere(np.atleast_1d(bad))[0])
        value = float(np.atleast_1d(norm)[first])
        raise ValueError(f"{name}: quaternion at index {first} has norm {value:.6g}, expected 1 (tol {tol:g})")
    return q / norm[..., None]


def quat_to_matrix(q, name: str = "q") -> np.ndarray:
    """Rotation matrices (..., 3, 3) from unit quaternions ``[x, y, z, w]`` (..., 4)."""
    q = check_quaternion(q, name)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(R, name: str = "R") -> np.ndarray:
    """Unit quaternions ``[x, y, z, w]`` with ``w >= 0`` from rotation matrices (..., 3, 3)."""
    R = _check_rotation(R, name)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat(canonical=True)
    return q.reshape(R.shape[:-2] + (4,))


def pose_to_transform(position, quaternion, name: str = "pose") -> np.ndarray:
    """``T`` from a position (3,) and a quaternion ``[x, y, z, w]``."""
    p = np.asarray(position, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: position must be 3 finite numbers, got {p.tolist()}")
    return make_transform(quat_to_matrix(quaternion, name), p)


def transform_to_pose(T, name: str = "T") -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), quaternion ``[x, y, z, w]``) from a rigid ``T``."""
    T = check_transform(T, name)
    return T[:3, 3].copy(), matrix_to_quat(T[:3, :3], name)


def matrix_to_rot6d(R, name: str = "R") -> np.ndarray:
    """The 6D rotation ``[r11, r21, r31, r12, r22, r32]`` (..., 6) of rotation matrices (..., 3, 3)."""
    R = _check_rotation(R, name)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def rot6d_to_matrix(r6, name: str = "rot6d") -> np.ndarray:
    """Rotation matrices (..., 3, 3) from 6D rotations (..., 6), orthonormalised by Gram-Schmidt."""
    r6 = np.asarray(r6, dtype=np.float64)
    if r6.shape[-1:] != (6,):
        raise ValueError(f"{name}: expected shape (..., 6), got {r6.shape}")
    if not np.all(np.isfinite(r6)):
        raise ValueError(f"{name}: contains NaN or inf")
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    b1 = a1 / n1
    a2_perp = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2_perp, axis=-1, keepdims=True)
    if np.any(n1 < 1e-9) or np.any(n2 < 1e-9):
        raise ValueError(f"{name}: degenerate 6D rotation (zero or parallel columns)")
    b2 = a2_perp / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def _check_rotation(R, name: str) -> np.ndarray:
    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"{name}: expected rotation matrices of shape (..., 3, 3), got {R.shape}")
    if not np.all(np.isfinite(R)):
        raise ValueError(f"{name}: rotation contains NaN or inf")
    eye = np.eye(3)
    err = np.abs(np.swapaxes(R, -1, -2) @ R - eye).max(initial=0.0)
    if err > RIGID_TOL or np.any(np.abs(np.linalg.det(R) - 1.0) > RIGID_TOL):
        raise ValueError(f"{name}: not a rotation (max |R^T R - I| = {err:.3g}, or det != +1)")
    return R


def poses_to_transforms(poses, name: str = "poses") -> np.ndarray:
    """(..., 4, 4) transforms from (..., 7) poses ``[x, y, z, qx, qy, qz, qw]``."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.shape[-1:] != (7,) or not np.all(np.isfinite(poses[..., :3])):
        raise ValueError(f"{name}: expected finite poses of shape (..., 7), got {poses.shape}")
    T = np.zeros(poses.shape[:-1] + (4, 4))
    T[..., :3, :3] = quat_to_matrix(poses[..., 3:], name)
    T[..., :3, 3] = poses[..., :3]
    T[..., 3, 3] = 1.0
    return T


def transforms_to_poses(T, name: str = "T") -> np.ndarray:
    """(..., 7) poses ``[x, y, z, qx, qy, qz, qw]`` (``qw >= 0``) from (..., 4, 4) rigid transforms."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[..., :3, 3], matrix_to_quat(T[..., :3, :3], name)], axis=-1)
