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

from dexbev.geometry.camera import R_GL_CV
from dexbev.sim.render_mesh import RENDER_MESHES, RenderMeshes, render_model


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
        raise ValueError(f"camera {camera_name!r} uses sensorsize/focal intrinsics; only fovy cameras are supported")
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
    """Offscreen RGB-D (and optional geom-segmentation) rendering of MuJoCo cameras.

    Tuned for headless CPU rendering: one render pass gives both colour and (reverse-Z, float32)
    depth; shadows, reflections, the skybox and MSAA are off. The GL context draws ``meshes``' lighter
    meshes (``dexbev.sim.render_mesh``; ``None`` draws the full ones); poses, colours and cameras come from
    ``model`` and the data at each render, so mutating the scene needs no new context.
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, meshes: RenderMeshes | None = RENDER_MESHES):
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"render size {width}x{height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (set <visual><global offwidth/offheight>)"
            )
        self.model, self.width, self.height, self.meshes = model, width, height, meshes
        self._gl = mujoco.GLContext(width, height)
        self._gl.make_current()
        samples = model.vis.quality.offsamples
        model.vis.quality.offsamples = 0  # no MSAA (read when the context is made)
        try:
            self._ctx = mujoco.MjrContext(render_model(model, meshes), mujoco.mjtFontScale.mjFONTSCALE_150)
        finally:
            model.vis.quality.offsamples = samples
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, width, height)
        # Depth buffer -> metric z, as mujoco.Renderer does for reverse-Z float depth.
        extent = model.stat.extent
        znear, zfar = np.float32(model.vis.map.znear * extent), np.float32(model.vis.map.zfar * extent)
        c = -(zfar + znear) / (zfar - znear)
        d = -(np.float32(2) * zfar * znear) / (zfar - znear)
        self._c, self._d = float(np.float32(-0.5) * c - np.float32(0.5)), float(np.float32(-0.5) * d)
        self._far = float(zfar)

    def render(self, data: mujoco.MjData, camera_name: str, segmentation: bool = False) -> RgbdFrame:
        self._gl.make_current()
        self._camera.fixedcamid = camera_id(self.model, camera_name)
        mujoco.mjv_updateScene(
            self.model, data, self._option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        rgb = np.empty((self.height, self.width, 3), np.uint8)
        buffer = np.empty((self.height, self.width), np.float32)
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(rgb, buffer, self._rect, self._ctx)
        depth = (self._d / (buffer[::-1].astype(np.float64) + self._c)).astype(np.float32)
        depth[(depth >= 0.999 * self._far) | ~np.isfinite(depth)] = 0.0  # background: nothing was hit
        seg = self._segmentation() if segmentation else None
        K, T_world_cam = camera_from_mujoco(self.model, data, camera_name, self.width, self.height)
        return RgbdFrame(camera_name, np.ascontiguousarray(rgb[::-1]), depth, K, T_world_cam, seg)

    def _segmentation(self) -> np.ndarray:
        """Geom id per pixel (-1 for background or non-geom objects), by MuJoCo's id-colour pass."""
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        ids = np.empty((self.height, self.width, 3), np.uint8)
        mujoco.mjr_render(self._rect, self._scene, self._ctx)
        mujoco.mjr_readPixels(ids, None, self._rect, self._ctx)
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        segid = ids[::-1].astype(np.int64)
        segid = segid[..., 0] + (segid[..., 1] << 8) + (segid[..., 2] << 16)
        lookup = np.full(self._scene.ngeom + 1, -1, np.int32)
        for g in self._scene.geoms[: self._scene.ngeom]:
            if g.segid != -1 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[g.segid + 1] = g.objid
        return lookup[np.clip(segid, 0, self._scene.ngeom)]

    def close(self):
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._gl.free()
            self._ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
