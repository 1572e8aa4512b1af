"""Lighter meshes for rendering only: the same scene drawn from fewer triangles.

The benchmark's scenes hold about 180 k mesh faces (the robots' visual meshes are dense CAD exports), and
Mesa's software rasteriser pays for every one of them whatever the image size: at 128² that is about 11
triangles per pixel. ``render_model`` gives a copy of the model whose meshes are decimated by quadric edge
collapse (open3d) to ``face_ratio`` of their faces (never below ``min_faces``); the renderer uploads those to
its GL context and keeps drawing poses, colours and cameras from the simulated model, so physics, contacts and
every mutation of the scene are untouched. Meshes with a textured material keep their faces (their texture
coordinates would not survive decimation).

The default budget was chosen by ``render_agreement`` on every task and robot of the benchmark
(``benchmarks/render.py``): against the full meshes, the depth of ≥ 99 % of the robot's pixels is within
5 mm and the robot's segmentation IoU is ≥ 0.98. Decimated meshes are kept on disk by
``dexbev.geometry.mesh.decimate`` (``~/.cache/dexbev/meshes``; ``DEXBEV_CACHE_DIR`` moves it).
"""

from __future__ import annotations

import copy
import hashlib
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from dexbev.geometry.mesh import DECIMATION_VERSION, decimate, vertex_normals


@dataclass(frozen=True)
class RenderMeshes:
    """How far the renderer's meshes are decimated: each to ``face_ratio`` of its faces, at least ``min_faces``."""

    face_ratio: float = 0.25
    min_faces: int = 400

    def __post_init__(self):
        if not 0 < self.face_ratio <= 1 or self.min_faces < 4:
            raise ValueError(f"RenderMeshes needs 0 < face_ratio <= 1 and min_faces >= 4, got {self}")

    def identity(self) -> dict:
        """What the rendered images depend on (recorded with generated data)."""
        return {**asdict(self), "version": DECIMATION_VERSION}


#: What the benchmark renders with; ``None`` draws the full meshes.
RENDER_MESHES: RenderMeshes | None = RenderMeshes()


def render_identity(meshes: RenderMeshes | None) -> dict | str:
    return meshes.identity() if meshes is not None else "full"


def render_meshes_named(name: str, where: str = "render_meshes") -> RenderMeshes | None:
    """A config's choice: ``light`` (``RENDER_MESHES``) or ``full`` (the model's own meshes)."""
    choices = {"light": RENDER_MESHES, "full": None}
    if str(name) not in choices:
        raise ValueError(f"{where}: {name!r} is not one of {sorted(choices)}")
    return choices[str(name)]


def recorded_render_meshes(sim: dict) -> RenderMeshes | None:
    """What a sim-born episode's cameras drew, from its record (``meta["sim"]``): its ``render_meshes``, or the
    full meshes for an episode recorded before the renderer had lighter ones. A replay draws the same."""
    return render_meshes_named(sim.get("render_meshes", "full"), "the episode's sim record: render_meshes")


def _textured_meshes(model: mujoco.MjModel) -> set[int]:
    out = set()
    for g in range(model.ngeom):
        mat = model.geom_matid[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and mat >= 0 and (model.mat_texid[mat] >= 0).any():
            out.add(int(model.geom_dataid[g]))
    return out


def _mesh(model: mujoco.MjModel, i: int) -> tuple[np.ndarray, np.ndarray]:
    va, vn = model.mesh_vertadr[i], model.mesh_vertnum[i]
    fa, fn = model.mesh_faceadr[i], model.mesh_facenum[i]
    return model.mesh_vert[va : va + vn].astype(np.float64), model.mesh_face[fa : fa + fn].copy()


def _scene_key(model: mujoco.MjModel, meshes: RenderMeshes) -> str:
    h = hashlib.sha256(repr(meshes.identity()).encode())
    for a in (model.mesh_vertadr, model.mesh_vertnum, model.mesh_faceadr, model.mesh_facenum):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(np.ascontiguousarray(model.mesh_vert).tobytes())
    h.update(np.ascontiguousarray(model.mesh_face).tobytes())
    h.update(repr(sorted(_textured_meshes(model))).encode())
    return h.hexdigest()[:24]


_SCENES: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {}


def decimated_meshes(model: mujoco.MjModel, meshes: RenderMeshes) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """``{mesh id: (vertices, faces)}`` for each mesh the budget decimates (``dexbev.geometry.mesh.decimate``,
    which keeps them on disk), once per process and scene."""
    key = _scene_key(model, meshes)
    if key not in _SCENES:
        out = {}
        textured = _textured_meshes(model)
        for i in range(model.nmesh):
            target = max(meshes.min_faces, int(model.mesh_facenum[i] * meshes.face_ratio))
            if i in textured or model.mesh_facenum[i] <= target:
                continue
            vertices, faces = decimate(*_mesh(model, i), target)
            if 4 <= len(faces) < model.mesh_facenum[i]:
                out[i] = (vertices, faces.astype(np.int32))
        _SCENES[key] = out
    return _SCENES[key]


def render_model(model: mujoco.MjModel, meshes: RenderMeshes | None = RENDER_MESHES) -> mujoco.MjModel:
    """A copy of ``model`` whose meshes are decimated for drawing (``model`` itself when ``meshes`` is None).

    Each decimated mesh is written over the start of its own slices of the mesh arrays (never longer than the
    original), with smooth vertex normals and no texture coordinates, so every address stays valid."""
    if meshes is None:
        return model
    out = copy.deepcopy(model)
    for i, (vertices, faces) in decimated_meshes(model, meshes).items():
        va, fa, na = model.mesh_vertadr[i], model.mesh_faceadr[i], model.mesh_normaladr[i]
        nv, nf = len(vertices), len(faces)
        if nv > model.mesh_vertnum[i] or nv > model.mesh_normalnum[i] or nf > model.mesh_facenum[i]:
            continue  # cannot happen for a decimation; kept full rather than overrun the next mesh
        out.mesh_vert[va : va + nv] = vertices
        out.mesh_vertnum[i] = nv
        out.mesh_face[fa : fa + nf] = faces
        out.mesh_facenum[i] = nf
        out.mesh_normal[na : na + nv] = vertex_normals(vertices, faces)
        out.mesh_normalnum[i] = nv
        out.mesh_facenormal[fa : fa + nf] = faces
        out.mesh_texcoordnum[i] = 0
        out.mesh_texcoordadr[i] = -1
    return out


def scene_faces(model: mujoco.MjModel) -> int:
    return int(np.sum(model.mesh_facenum))


@dataclass(frozen=True)
class RenderAgreement:
    """How one camera's image from the lighter meshes agrees with the full meshes' image, on the robot's pixels."""

    robot_pixels: int  # the robot's pixels in the full meshes' segmentation
    depth_within: float  # of those, the share whose depth is within the tolerance in the lighter image
    robot_iou: float  # IoU of the robot's masks in the two segmentations
    rgb_mean_abs: float  # mean absolute colour difference over the image, in 8-bit levels


def render_agreement(full, light, robot_geoms: np.ndarray, tolerance_m: float = 0.005) -> RenderAgreement:
    """Compare two segmented ``RgbdFrame`` of one camera and state (``robot_geoms[geom id]``: is it the robot's,
    with one more entry for the background's -1)."""
    robot_full, robot_light = robot_geoms[full.segmentation], robot_geoms[light.segmentation]
    n = int(robot_full.sum())
    close = np.abs(full.depth - light.depth)[robot_full] <= tolerance_m
    union = int((robot_full | robot_light).sum())
    return RenderAgreement(
        robot_pixels=n,
        depth_within=float(close.mean()) if n else 1.0,
        robot_iou=float((robot_full & robot_light).sum() / union) if union else 1.0,
        rgb_mean_abs=float(np.abs(full.rgb.astype(np.int16) - light.rgb).mean()),
    )
