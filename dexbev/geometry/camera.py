"""Pinhole cameras in the OpenCV convention and their aligned vertex maps (docs/design.md#conventions).

OpenCV camera frame: x right, y down, z forward. ``K`` is 3x3 in pixels with pixel centres at
integer coordinates (an ideal centred camera has ``cx = (W - 1) / 2``). Depth is metric z-depth
along the camera's z axis, float32 metres; ``0``, negative, NaN and inf are invalid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from dexbev.geometry.se3 import check_transform

#: OpenGL / MuJoCo camera axes (x right, y up, z backward) -> OpenCV axes: ``R_world_cv = R_world_gl @ R_GL_CV``.
R_GL_CV = np.diag([1.0, -1.0, -1.0])


#: No camera's focal length or principal point lies this many pixels out (1000x a 10 000-pixel-wide sensor).
MAX_FOCAL_PX = 1e7


def check_intrinsics(K, name: str = "K", size: tuple[int, int] | None = None) -> np.ndarray:
    """Validate a 3x3 pinhole matrix (positive focal lengths, last row ``[0, 0, 1]``); float64.

    Focal lengths and principal points beyond ``MAX_FOCAL_PX`` are refused; with the image ``size`` (height, width),
    focal lengths over 1000x the image and principal points more than an image away from it are refused too (a unit
    or parsing error, never a real lens).
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 intrinsic matrix, got shape {K.shape}")
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name}: intrinsics contain NaN or inf:\n{K}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"{name}: focal lengths must be positive, got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
    if K[1, 0] != 0 or np.any(K[2] != (0.0, 0.0, 1.0)):
        raise ValueError(f"{name}: not a pinhole matrix (expected K[1,0] = 0 and last row [0, 0, 1]):\n{K}")
    if size is not None:
        h, w = size
        if max(K[0, 0], K[1, 1]) > 1000.0 * max(h, w):
            raise ValueError(
                f"{name}: focal length fx={K[0, 0]:g}, fy={K[1, 1]:g} px is implausible for a {w}x{h} image "
                "(over 1000x its size); check the calibration's units"
            )
        if not (-w <= K[0, 2] <= 2 * w and -h <= K[1, 2] <= 2 * h):
            raise ValueError(
                f"{name}: principal point ({K[0, 2]:g}, {K[1, 2]:g}) lies more than an image away from "
                f"the {w}x{h} image"
            )
    if max(K[0, 0], K[1, 1]) > MAX_FOCAL_PX or max(abs(K[0, 2]), abs(K[1, 2])) > MAX_FOCAL_PX:
        raise ValueError(
            f"{name}: fx={K[0, 0]:g}, fy={K[1, 1]:g}, cx={K[0, 2]:g}, cy={K[1, 2]:g} px is implausible for any camera "
            f"(over {MAX_FOCAL_PX:g} px); check the calibration's units"
        )
    return K


def check_depth(depth, name: str = "depth") -> np.ndarray:
    """Validate a metric depth map (H, W) and return it as C-contiguous float32.

    Integer depth (e.g. uint16 millimetres) is refused: convert it once at ingestion with an
    explicit ``depth_scale`` so the unit is recorded.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"{name}: expected a depth map of shape (H, W), got {depth.shape}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise ValueError(
            f"{name}: depth has integer dtype {depth.dtype}; convert it to float32 metres with an "
            "explicit depth_scale at ingestion"
        )
    return np.ascontiguousarray(depth, dtype=np.float32)


def pixel_rays(K, height: int, width: int) -> np.ndarray:
    """``K^-1 [u, v, 1]^T`` for every pixel: (H, W, 3) float64 rays with z = 1."""
    return _rays(check_intrinsics(K).tobytes(), int(height), int(width)).copy()


@lru_cache(maxsize=32)
def _rays(K_bytes: bytes, height: int, width: int) -> np.ndarray:
    """``pixel_rays``, read-only and kept while a camera's intrinsics stay the same (a frame at a time, a deployed
    policy lifts the same camera again and again)."""
    K_inv = np.linalg.inv(np.frombuffer(K_bytes).reshape(3, 3))
    u = np.arange(width, dtype=np.float64)
    v = np.arange(height, dtype=np.float64)
    rays = u[None, :, None] * K_inv[:, 0] + v[:, None, None] * K_inv[:, 1] + K_inv[:, 2]
    rays.setflags(write=False)
    return rays


def backproject(depth, K) -> np.ndarray:
    """Camera-frame points ``K^-1 [u, v, 1]^T D(u, v)``: (H, W, 3) float32, NaN where depth is invalid."""
    return _lift(depth, K, None)


def aligned_vertex_map(depth, K, T_bev_cam) -> np.ndarray:
    """The aligned vertex map ``T_bev_cam @ P_cam``: (H, W, 3) float32 in the BEV frame, NaN where invalid."""
    return _lift(depth, K, check_transform(T_bev_cam, "T_bev_cam"))


def _lift(depth, K, T_out_cam: np.ndarray | None) -> np.ndarray:
    depth = check_depth(depth).astype(np.float64)
    depth[~(np.isfinite(depth) & (depth > 0))] = np.nan
    dirs = _rays(check_intrinsics(K).tobytes(), *depth.shape)
    if T_out_cam is None:
        return (dirs * depth[..., None]).astype(np.float32)
    dirs = dirs @ T_out_cam[:3, :3].T
    return (dirs * depth[..., None] + T_out_cam[:3, 3]).astype(np.float32)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` (OpenCV axes) of a camera at ``eye`` looking at ``target``, with ``up`` up the image."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:  # looking along `up`: any right vector will do
        x = np.cross(z, (0.0, 1.0, 0.0)) if abs(z[1]) < 0.9 else np.cross(z, (1.0, 0.0, 0.0))
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return T


def scale_intrinsics(K, from_hw: tuple[int, int], to_hw: tuple[int, int]) -> np.ndarray:
    """Intrinsics of an image resized from ``from_hw`` to ``to_hw`` (pixel centres at integers)."""
    K = check_intrinsics(K).copy()
    sy, sx = to_hw[0] / from_hw[0], to_hw[1] / from_hw[1]
    K[0, 0] *= sx
    K[0, 1] *= sx
    K[1, 1] *= sy
    K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return K


@dataclass(frozen=True, eq=False)
class CameraView:
    """One calibrated camera observation: RGB, optional metric depth, ``K`` and ``T_bev_cam``.

    ``depth`` may be ``None`` for an RGB-only view (it then contributes no points to the BEV image
    and is represented by its vertex spectrum instead).
    """

    rgb: np.ndarray
    depth: np.ndarray | None
    K: np.ndarray
    T_bev_cam: np.ndarray
    name: str = "camera"

    def __post_init__(self):
        rgb = np.asarray(self.rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"view '{self.name}': rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
        object.__setattr__(self, "rgb", np.ascontiguousarray(rgb))
        if self.depth is not None:
            depth = check_depth(self.depth, f"view '{self.name}' depth")
            if depth.shape != rgb.shape[:2]:
                raise ValueError(
                    f"view '{self.name}': depth shape {depth.shape} differs from rgb shape {rgb.shape[:2]}"
                )
            object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "K", check_intrinsics(self.K, f"view '{self.name}' K"))
        object.__setattr__(self, "T_bev_cam", check_transform(self.T_bev_cam, f"view '{self.name}' T_bev_cam"))

    @property
    def shape(self) -> tuple[int, int]:
        return self.rgb.shape[:2]

    def vertex_map(self) -> np.ndarray:
        """This view's aligned vertex map (H, W, 3) in the BEV frame."""
        if self.depth is None:
            raise ValueError(f"view '{self.name}' has no depth; use its vertex spectrum instead")
        return aligned_vertex_map(self.depth, self.K, self.T_bev_cam)
