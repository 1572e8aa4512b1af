"""Triangle meshes rasterised into a camera's depth image and into the BEV grid (the robot layer).

A mesh is ``(vertices (V, 3), faces (F, 3) int)``. Both rasterisers scan-convert each triangle with pixel (or
cell) centres at integers: every centre inside it gets the value interpolated from its corners, keeping the
smallest and the largest per pixel. A triangle smaller than a pixel still marks the pixels of its corners,
so thin parts (a gripper finger seen edge-on) do not vanish.

* ``mesh_depth``: the z-depth of the nearest surface per pixel of a pinhole camera (OpenCV convention, K
  with integer pixel centres). Inverse depth is affine in screen space, so it is what is interpolated.
  Triangles are clipped at ``z = near`` (a camera on the wrist sits inside the hand's hull).
* ``mesh_bev``: the highest and lowest surface point over each BEV cell (docs/design.md#conventions: pixel mapping), a
  slab from which the top-down robot layer is read.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@nb.njit(**_JIT)
def _raster(x0, y0, v0, x1, y1, v1, x2, y2, v2, lo, hi):
    """Scan-convert one triangle (u right, v down, centres at integers) into ``lo`` / ``hi`` (min / max)."""
    h, w = lo.shape
    for px, py, val in ((x0, y0, v0), (x1, y1, v1), (x2, y2, v2)):  # corners: sub-pixel triangles keep pixels
        c, r = int(np.floor(px + 0.5)), int(np.floor(py + 0.5))
        if 0 <= c < w and 0 <= r < h:
            lo[r, c] = min(lo[r, c], val)
            hi[r, c] = max(hi[r, c], val)
    area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    if abs(area) < 1e-12:
        return
    c0 = max(0, int(np.ceil(min(x0, min(x1, x2)))))
    c1 = min(w - 1, int(np.floor(max(x0, max(x1, x2)))))
    r0 = max(0, int(np.ceil(min(y0, min(y1, y2)))))
    r1 = min(h - 1, int(np.floor(max(y0, max(y1, y2)))))
    inv = 1.0 / area
    # Each barycentric is affine in c along a row, with a slope fixed per triangle: the columns where all three
    # can pass the test, padded by the affine form's rounding against the per-centre formula (``slack``, in
    # barycentric units) and a column each side. The exact test below still decides each centre, so the result is
    # the full scan's, over fewer centres. Narrow triangles (most of them) scan their few columns as they are.
    s0, s1 = (y1 - y2) * inv, (y2 - y0) * inv
    slopes = (s0, s1, -s0 - s1)
    prune = c1 - c0 >= 4
    if prune:
        mag = (abs(x0) + abs(x1) + abs(x2) + c1 + 1.0) * (abs(y0) + abs(y1) + abs(y2) + r1 + 1.0) * abs(inv)
        slack = 1e-9 + 1e-14 * mag
        inv_slopes = (1.0 / s0 if s0 != 0.0 else 0.0, 1.0 / s1 if s1 != 0.0 else 0.0)
        inv_slopes = inv_slopes + (1.0 / slopes[2] if slopes[2] != 0.0 else 0.0,)
    for r in range(r0, r1 + 1):
        lo_c, hi_c = float(c0), float(c1)
        if prune:
            a0 = (x1 * (y2 - r) - x2 * (y1 - r)) * inv
            a1 = (x2 * (y0 - r) - x0 * (y2 - r)) * inv
            for a, s, inv_s in zip((a0, a1, 1.0 - a0 - a1), slopes, inv_slopes):
                if s > 0.0:
                    bound = -(a + slack) * inv_s - 1.0
                    if bound > lo_c:
                        lo_c = bound
                elif s < 0.0:
                    bound = -(a + slack) * inv_s + 1.0
                    if bound < hi_c:
                        hi_c = bound
                elif a < -slack:
                    hi_c = lo_c - 1.0
            if lo_c > hi_c:
                continue
        for c in range(int(np.floor(lo_c)), int(np.ceil(hi_c)) + 1):
            b0 = ((x1 - c) * (y2 - r) - (x2 - c) * (y1 - r)) * inv
            b1 = ((x2 - c) * (y0 - r) - (x0 - c) * (y2 - r)) * inv
            b2 = 1.0 - b0 - b1
            if b0 >= -1e-9 and b1 >= -1e-9 and b2 >= -1e-9:
                val = b0 * v0 + b1 * v1 + b2 * v2
                lo[r, c] = min(lo[r, c], val)
                hi[r, c] = max(hi[r, c], val)


@nb.njit(**_JIT)
def _project_raster(a, b, c, fx, fy, cx, cy, inv_hi, scratch):
    """Project one camera-frame triangle (all corners in front) and raster its inverse depth (max kept)."""
    _raster(
        fx * a[0] / a[2] + cx,
        fy * a[1] / a[2] + cy,
        1.0 / a[2],
        fx * b[0] / b[2] + cx,
        fy * b[1] / b[2] + cy,
        1.0 / b[2],
        fx * c[0] / c[2] + cx,
        fy * c[1] / c[2] + cy,
        1.0 / c[2],
        scratch,
        inv_hi,
    )


@nb.njit(**_JIT)
def _camera_raster(verts, faces, fx, fy, cx, cy, near, inv_hi, scratch):
    """Inverse depth of the nearest surface per pixel (``inv_hi``), each triangle clipped at ``z = near``."""
    # Each vertex is projected once (a vertex is shared by about six faces; the same arithmetic per corner), with
    # an outcode: which side of the image it lies beyond (corner pixels at floor(x + 0.5), so beyond -0.5 and
    # W - 0.5). A face in front of the camera whose three corners lie beyond one side draws nothing: skipped.
    h, w = inv_hi.shape
    screen = np.empty_like(verts)
    outside = np.empty(verts.shape[0], np.int64)
    for i in range(verts.shape[0]):
        x = fx * verts[i, 0] / verts[i, 2] + cx
        y = fy * verts[i, 1] / verts[i, 2] + cy
        screen[i, 0], screen[i, 1], screen[i, 2] = x, y, 1.0 / verts[i, 2]
        code = (x < -0.5) | ((x >= w - 0.5) << 1) | ((y < -0.5) << 2) | ((y >= h - 0.5) << 3)
        outside[i] = code | ((verts[i, 2] < near) << 4)
    for i in range(faces.shape[0]):
        codes = (outside[faces[i, 0]], outside[faces[i, 1]], outside[faces[i, 2]])
        if (codes[0] & codes[1] & codes[2]) != 0 and ((codes[0] | codes[1] | codes[2]) & 16) == 0:
            continue
        p = (verts[faces[i, 0]], verts[faces[i, 1]], verts[faces[i, 2]])
        behind = (p[0][2] < near, p[1][2] < near, p[2][2] < near)
        n = int(behind[0]) + int(behind[1]) + int(behind[2])
        if n == 0:
            a, b, c = screen[faces[i, 0]], screen[faces[i, 1]], screen[faces[i, 2]]
            _raster(a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], scratch, inv_hi)
        elif n < 3:
            # Corner k is the odd one out: the only one behind (n = 1) or the only one in front (n = 2).
            k = 0
            for j in range(3):
                if behind[j] == (n == 1):
                    k = j
            a, b, c = p[k], p[(k + 1) % 3], p[(k + 2) % 3]
            pb = a + (b - a) * ((near - a[2]) / (b[2] - a[2]))
            pc = a + (c - a) * ((near - a[2]) / (c[2] - a[2]))
            if n == 1:
                _project_raster(pb, b, c, fx, fy, cx, cy, inv_hi, scratch)
                _project_raster(pb, c, pc, fx, fy, cx, cy, inv_hi, scratch)
            else:
                _project_raster(a, pb, pc, fx, fy, cx, cy, inv_hi, scratch)


@nb.njit(**_JIT)
def _bev_raster(verts, faces, half, inv_s, lo, hi):
    for i in range(faces.shape[0]):
        a, b, c = verts[faces[i, 0]], verts[faces[i, 1]], verts[faces[i, 2]]
        _raster(
            (a[0] + half) * inv_s - 0.5,
            (half - a[1]) * inv_s - 0.5,
            a[2],
            (b[0] + half) * inv_s - 0.5,
            (half - b[1]) * inv_s - 0.5,
            b[2],
            (c[0] + half) * inv_s - 0.5,
            (half - c[1]) * inv_s - 0.5,
            c[2],
            lo,
            hi,
        )


@nb.njit(**_JIT)
def _move_parts(local, starts, R, t, out):
    for k in range(starts.shape[0] - 1):
        R00, R01, R02 = R[k, 0, 0], R[k, 0, 1], R[k, 0, 2]
        R10, R11, R12 = R[k, 1, 0], R[k, 1, 1], R[k, 1, 2]
        R20, R21, R22 = R[k, 2, 0], R[k, 2, 1], R[k, 2, 2]
        for i in range(starts[k], starts[k + 1]):
            x, y, z = local[i, 0], local[i, 1], local[i, 2]
            out[i, 0] = R00 * x + R01 * y + R02 * z + t[k, 0]
            out[i, 1] = R10 * x + R11 * y + R12 * z + t[k, 1]
            out[i, 2] = R20 * x + R21 * y + R22 * z + t[k, 2]


def move_parts(local: np.ndarray, starts: np.ndarray, T_parts: np.ndarray) -> np.ndarray:
    """(V, 3) vertices of a mesh of rigid parts, part ``k`` (vertices ``starts[k]:starts[k + 1]`` of ``local``,
    in its own frame) moved by ``T_parts[k]`` (4x4): one pass, not one matrix product per part."""
    local = np.ascontiguousarray(local, dtype=np.float64)
    starts = np.ascontiguousarray(starts, dtype=np.int64)
    T_parts = np.asarray(T_parts, dtype=np.float64)
    bounded = starts.ndim == 1 and len(starts) > 0 and starts[0] >= 0 and starts[-1] <= len(local)
    if not bounded or np.any(np.diff(starts) < 0) or T_parts.shape != (len(starts) - 1, 4, 4):
        raise ValueError(f"move_parts: {len(T_parts)} transforms for part bounds {starts.tolist()} of {len(local)}")
    out = np.empty_like(local)
    _move_parts(local, starts, np.ascontiguousarray(T_parts[:, :3, :3]), np.ascontiguousarray(T_parts[:, :3, 3]), out)
    return out


def move_mesh(vertices: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(V, 3) vertices moved by one rigid transform: ``move_parts`` with a single part (numpy's (V, 3) @ (3, 3)
    takes 10x as long on a robot's 19 k vertices)."""
    return move_parts(vertices, np.array([0, len(vertices)]), np.asarray(T, dtype=np.float64)[None])


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"a mesh is vertices (V, 3) and faces (F, 3), got {v.shape} and {f.shape}")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"mesh faces index vertices 0..{len(v) - 1}, got {f.min()}..{f.max()}")
    return v, f


def mesh_depth(vertices, faces, K, T_cam_mesh, shape: tuple[int, int], near: float = 0.01) -> np.ndarray:
    """(H, W) float32 z-depth of the nearest triangle per pixel, 0 where none; the mesh in its own frame,
    ``T_cam_mesh`` that frame in the camera's, ``K`` the pinhole matrix."""
    v, f = _check_mesh(vertices, faces)
    T = np.asarray(T_cam_mesh, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    inv_hi = np.zeros(shape)
    scratch = np.zeros(shape)  # the kernel's minimum, unused for depth
    _camera_raster(move_mesh(v, T), f, K[0, 0], K[1, 1], K[0, 2], K[1, 2], near, inv_hi, scratch)
    return np.where(inv_hi > 0, 1.0 / np.where(inv_hi > 0, inv_hi, 1.0), 0.0).astype(np.float32)


def mesh_bev(vertices, faces, grid) -> tuple[np.ndarray, np.ndarray]:
    """(top, bottom): (R, R) float32 highest and lowest surface height over each cell of a ``BevGrid``, NaN
    where no triangle covers it; the mesh in the BEV frame. Heights are not clipped to the grid's z range:
    the robot layer reports the whole arm."""
    v, f = _check_mesh(vertices, faces)
    r = grid.resolution
    lo = np.full((r, r), np.inf)
    hi = np.full((r, r), -np.inf)
    _bev_raster(v, f, grid.extent / 2, r / grid.extent, lo, hi)
    empty = ~np.isfinite(hi)
    top, bottom = hi.astype(np.float32), lo.astype(np.float32)
    top[empty] = np.nan
    bottom[empty] = np.nan
    return top, bottom


#: Bumped when ``decimate`` itself changes, so meshes cached on disk are decimated again.
DECIMATION_VERSION = 1


def decimate(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse (open3d) to about ``target_faces`` faces; a mesh with no more faces comes back as it
    is. Coincident vertices (split at texture or normal seams) are merged first, so seams do not stop the collapse.
    Results are kept on disk (``mesh_cache_dir()``), keyed by the mesh's bytes and the target, so a process pays
    for open3d (1.5 s to import) once per mesh and machine."""
    vertices = np.ascontiguousarray(vertices, np.float64)
    faces = np.ascontiguousarray(faces, np.int64)
    if len(faces) <= target_faces:
        return vertices, faces
    key = hashlib.sha256(f"{DECIMATION_VERSION}:{int(target_faces)}".encode())
    key.update(vertices.tobytes())
    key.update(faces.tobytes())
    path = mesh_cache_dir() / f"{key.hexdigest()[:32]}.npz"
    try:
        with np.load(path) as z:
            return z["vertices"], z["faces"]
    except (OSError, KeyError, ValueError):
        pass
    import open3d as o3d  # lazy: only for a mesh not decimated on this machine before

    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces))
    mesh = mesh.merge_close_vertices(1e-7).simplify_quadric_decimation(int(target_faces))
    mesh.remove_degenerate_triangles()
    mesh.remove_unreferenced_vertices()
    out = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.triangles, np.int64)
    try:  # a cache that cannot be written is only slower
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez(tmp, vertices=out[0], faces=out[1])
        os.replace(tmp, path)
    except OSError:
        pass
    return out


def mesh_cache_dir() -> Path:
    """Where decimated meshes are kept: ``$DEXBEV_CACHE_DIR/meshes`` (default ``~/.cache/dexbev/meshes``)."""
    from dexbev.io import user_cache_dir

    return user_cache_dir("meshes")


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit length; zero where a vertex has no area around it)."""
    v = vertices[faces]
    face_normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
