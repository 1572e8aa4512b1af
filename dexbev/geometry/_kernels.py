"""Numba kernels of the BEV rasteriser (single-threaded, allocation-light, cached on disk).

The z-buffer keeps one int64 key per BEV cell: ``(zq << 32) | (1 << 24) | rgb24``, where ``zq`` is
the point's height quantised to 31 bits over ``[z_min, z_max)`` and ``rgb24 = r << 16 | g << 8 | b``.
The largest key is the highest point, and a tie in ``zq`` goes to the larger packed colour, so the
result does not depend on the order of the points. Bit 24 marks the cell occupied (an empty cell
keeps key 0). Taking the maximum is branch-free, and the colour and height are decoded from the
key itself, so no second pass over the images is needed.
"""

from __future__ import annotations

import numba as nb
import numpy as np

_JIT = dict(cache=True, nogil=True, error_model="numpy")
# The per-row projection runs in float32 with FMA contraction so that LLVM vectorises it; NaN/inf
# semantics are kept (no nnan/ninf flags) because the validity test relies on them.
_JIT_ROW = dict(cache=True, nogil=True, error_model="numpy", fastmath={"contract", "reassoc", "nsz", "arcp"})

OCCUPIED = np.int64(1 << 24)


@nb.njit(**_JIT)
def scatter_points(points, colors, keys, half, inv_s, res, z_min, q_scale, q_max):
    """Z-buffer points (N, 3) with colours (N, 3) uint8; NaN and out-of-range points are dropped."""
    for i in range(points.shape[0]):
        x = np.float64(points[i, 0])
        y = np.float64(points[i, 1])
        z = np.float64(points[i, 2])
        fc = (x + half) * inv_s
        fr = (half - y) * inv_s
        q = (z - z_min) * q_scale
        if fc >= 0.0 and fc < res and fr >= 0.0 and fr < res and q >= 0.0 and q < q_max:
            cell = np.int64(fr) * res + np.int64(fc)
            key = (np.int64(q) << 32) | OCCUPIED | (np.int64(colors[i, 0]) << 16)
            key |= (np.int64(colors[i, 1]) << 8) | np.int64(colors[i, 2])
            keys[cell] = max(keys[cell], key)


@nb.njit(**_JIT_ROW)
def _project_row(d_row, u_f32, r0, r1, r2, c0, c1, c2, k0, k1, k2, res, q_max, cells, qs):
    """BEV cell (or -1 when invalid / outside) and quantised height of every pixel of one depth row."""
    fres = np.float32(res)
    zero = np.float32(0.0)
    for u in range(d_row.shape[0]):
        d = d_row[u]
        fu = u_f32[u]
        fc = k0 + d * (r0 + fu * c0)
        fr = k1 + d * (r1 + fu * c1)
        q = k2 + d * (r2 + fu * c2)
        # d > 0 also rejects NaN; d < inf rejects inf.
        ok = (d > zero) & (d < np.float32(np.inf)) & (fc >= zero) & (fc < fres) & (fr >= zero) & (fr < fres)
        ok = ok & (q >= zero) & (q < q_max)
        cell = np.int32(fr) * res + np.int32(fc)
        cells[u] = cell if ok else np.int32(-1)
        qs[u] = np.int32(q)


@nb.njit(**_JIT)
def scatter_depth(depth, rgb, row_coef, col_coef, const, keys, res, q_max):
    """Fused back-projection + z-buffer of one RGB-D image, without materialising points.

    For pixel (v, u) with depth d the BEV column, row and quantised height are affine in d:
    ``[fc, fr, q] = const + d * (row_coef[v] + u * col_coef)``; these float32 coefficients fold
    K^-1, T_bev_cam and the grid mapping together (see ``dexbev.geometry.bev``). Each row is first
    projected into two small buffers by a vectorised loop, then scattered. Neighbouring pixels of a row
    often share a cell (a VGA camera puts several in each 6.7 mm cell), so a run of them is reduced in a
    register and written once: one read-modify-write per run, not a chain of them through one address.
    """
    h, w = depth.shape
    u_f32 = np.arange(w).astype(np.float32)
    cells = np.empty(w, np.int32)
    qs = np.empty(w, np.int32)
    res32 = np.int32(res)
    q_max32 = np.float32(q_max)
    c0, c1, c2 = col_coef[0], col_coef[1], col_coef[2]
    k0, k1, k2 = const[0], const[1], const[2]
    for v in range(h):
        _project_row(
            depth[v],
            u_f32,
            row_coef[v, 0],
            row_coef[v, 1],
            row_coef[v, 2],
            c0,
            c1,
            c2,
            k0,
            k1,
            k2,
            res32,
            q_max32,
            cells,
            qs,
        )
        rgb_row = rgb[v]
        run_cell = np.int32(-1)
        run_key = np.int64(0)
        for u in range(w):
            cell = cells[u]
            if cell >= 0:
                key = (np.int64(qs[u]) << 32) | OCCUPIED | (np.int64(rgb_row[u, 0]) << 16)
                key |= (np.int64(rgb_row[u, 1]) << 8) | np.int64(rgb_row[u, 2])
                if cell == run_cell:
                    run_key = max(run_key, key)
                else:
                    if run_cell >= 0:
                        keys[run_cell] = max(keys[run_cell], run_key)
                    run_cell = cell
                    run_key = key
        if run_cell >= 0:
            keys[run_cell] = max(keys[run_cell], run_key)


@nb.njit(**_JIT)
def decode_keys(keys, z_min, q_step, out_rgb, out_height):
    """Colour and height (the centre of the winning height quantum) of every occupied cell."""
    for cell in range(keys.shape[0]):
        k = keys[cell]
        if k != 0:
            out_rgb[cell, 0] = (k >> 16) & 255
            out_rgb[cell, 1] = (k >> 8) & 255
            out_rgb[cell, 2] = k & 255
            out_height[cell] = z_min + (np.float64(k >> 32) + 0.5) * q_step


@nb.njit(**_JIT)
def fill_holes(keys, res, radius):
    """A copy of the z-buffer in which each empty cell holds the largest key within ``radius`` cells
    (square window) of it in ``keys``; occupied cells are unchanged."""
    out = keys.copy()
    for r in range(res):
        r0, r1 = max(0, r - radius), min(res, r + radius + 1)
        for c in range(res):
            if keys[r * res + c] != 0:
                continue
            c0, c1 = max(0, c - radius), min(res, c + radius + 1)
            best = np.int64(0)
            for rr in range(r0, r1):
                for cc in range(c0, c1):
                    best = max(best, keys[rr * res + cc])
            out[r * res + c] = best
    return out


@nb.njit(**_JIT_ROW)
def fill_spectrum(row_dirs, col_dir, t, depths, out):
    """``out[v, u, j] = t + depths[j] * (row_dirs[v] + u * col_dir)``: the vertex spectrum, in float32."""
    h, w, m = out.shape[0], out.shape[1], out.shape[2]
    for v in range(h):
        for u in range(w):
            dx = row_dirs[v, 0] + np.float32(u) * col_dir[0]
            dy = row_dirs[v, 1] + np.float32(u) * col_dir[1]
            dz = row_dirs[v, 2] + np.float32(u) * col_dir[2]
            for j in range(m):
                d = depths[j]
                out[v, u, j, 0] = t[0] + d * dx
                out[v, u, j, 1] = t[1] + d * dy
                out[v, u, j, 2] = t[2] + d * dz
