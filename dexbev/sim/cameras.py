"""MuJoCo cameras in the OpenCV convention, and an offscreen RGB-D renderer.

MuJoCo (OpenGL) cameras look along -z with y up; OpenCV cameras look along +z with y down, so
``R_world_cv = R_world_gl @ diag(1, -1, -1)``. MuJoCo's vertical field of view gives
``fy = (H / 2) / tan(fovy / 2)`` and square pixels ``fx = fy``; the principal point is the image
centre in integer-centred pixel coordinates, ``((W - 1) / 2, (H - 1) / 2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: Flip from the OpenGL camera axes to the OpenCV ones (and back: it is its own inverse).
R_GL_CV = np.diag([1.0, -1.0, -1.0])


def camera_id(model: mujoco.MjModel, camera_name: str) -> int:
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
    if cam < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        raise ValueError(f"camera {camera_name!r} is not in the model; it has {names}")
    return cam


def camera_intrinsics(model: mujoco.MjModel, camera_name: str, width: int, height: int) -> np.ndarray:
    """The OpenCV ``K`` of a MuJoCo camera rendered at ``width`` x ``height``."""
    cam = camera_id(model, camera_name)
    if np.any(model.cam_sensorsize[cam] > 0):
        raise ValueError(
            f"camera {camera_name!r} uses sensorsize/focal intrinsics; only fovy cameras are supported"
        )
    fy = (height / 2.0) / np.tan(np.deg2rad(model.cam_fovy[cam]) / 2.0)
    return np.array([[fy, 0.0, (width - 1) / 2.0], [0.0, fy, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def camera_from_mujoco(model: mujoco.MjModel, data: mujoco.MjData, camera_name: str, width: int, height: int):
    """``(K, T_world_cam)`` of a MuJoCo camera in the OpenCV convention (call after ``mj_forward``)."""
    cam = camera_id(model, camera_name)
    T_world_cam = np.eye(4)
    T_world_cam[:3, :3] = data.cam_xmat[cam].reshape(3, 3) @ R_GL_CV
    T_world_cam[:3, 3] = data.cam_xpos[cam]
    return camera_intrinsics(model, camera_name, width, height), T_world_cam


def mjcf_camera_attributes(T_world_cam) -> dict[str, str]:
    """``pos`` and ``xyaxes`` attributes of an MJCF ``<camera>`` with the given OpenCV pose."""
    R_world_gl = np.asarray(T_world_cam)[:3, :3] @ R_GL_CV
    fmt = lambda v: " ".join(f"{x:.9g}" for x in v)  # noqa: E731
    return {"pos": fmt(T_world_cam[:3, 3]), "xyaxes": fmt(np.concatenate([R_world_gl[:, 0], R_world_gl[:, 1]]))}


@dataclass(frozen=True)
class RgbdFrame:
    """One rendered camera image with its OpenCV calibration (depth 0 where nothing was hit)."""

    name: str
    rgb: np.ndarray  # (H, W, 3) uint8, row 0 at the top
    depth: np.ndarray  # (H, W) float32 metres, z-depth
    K: np.ndarray
    T_world_cam: np.ndarray
    segmentation: np.ndarray | None = None  # (H, W) int32 geom id, -1 for background


class RgbdRenderer:
    """Offscreen RGB-D (and optional geom-segmentation) rendering of MuJoCo cameras, shadows off."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"render size {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (set <visual><global offwidth/offheight>)"
            )
        self.model, self.width, self.height = model, width, height
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._far = model.vis.map.zfar * model.stat.extent

    def render(self, data: mujoco.MjData, camera_name: str, segmentation: bool = False) -> RgbdFrame:
        r = self._renderer
        r.update_scene(data, camera=camera_name)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        rgb = r.render().copy()
        r.enable_depth_rendering()
        depth = r.render().astype(np.float32)
        r.disable_depth_rendering()
        depth[depth >= 0.999 * self._far] = 0.0  # background: no surface was hit
        seg = None
        if segmentation:
            r.enable_segmentation_rendering()
            ids = r.render()
            r.disable_segmentation_rendering()
            seg = np.where(ids[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), ids[..., 0], -1).astype(np.int32)
        K, T_world_cam = camera_from_mujoco(self.model, data, camera_name, self.width, self.height)
        return RgbdFrame(camera_name, rgb, depth, K, T_world_cam, seg)

    def close(self):
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
