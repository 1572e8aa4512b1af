"""Geometry-core performance on one core, printed as a table (median of repeats; ratio vs a plain reference).

    make bench            # or: .venv/bin/python benchmarks/geometry.py [--repeats N]

Rows:
* BEV from 3 rendered RGB-D views at 480x640 into 224^2: the fused kernel (``bev_from_views``),
  the plain vectorised-numpy reference, and the memory floor (one streaming pass over depth + RGB).
* Vertex spectrum for 3 views at 224^2, M = 32, vs a plain einsum over homogeneous pixels.
* Temporal normalisation (2 arms, 1000 frames) in ``keep`` and ``drop`` modes vs a Python loop,
  and spline resampling of action chunks.
"""

from __future__ import annotations

import argparse

import _common  # first: it sets the thread counts before numpy and torch load
import mujoco
import numba as nb
import numpy as np
from scipy.spatial.transform import Rotation

from dexbev.geometry import BevGrid, CameraView, bev_from_views, compose, invert_transform, lid_depths, vertex_spectrum
from dexbev.geometry.reference import bev_from_views_reference
from dexbev.sim.cameras import RgbdRenderer
from dexbev.sim.tabletop import demo_tabletop
from dexbev.temporal import normalize_timeline, resample, rotation_angle

_common.pin_one_core()


def median_ms(fn, repeats: int, warmup: int = 2) -> float:
    return 1e3 * _common.median_seconds(fn, repeats, warmup)


def rendered_views(width=640, height=480) -> list[CameraView]:
    scene = demo_tabletop(
        {"front": (0, 45, 1.3), "left": (125, 55, 1.2), "right": (-120, 35, 1.5)}, width=width, height=height
    )
    model = mujoco.MjModel.from_xml_string(scene.to_xml())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with RgbdRenderer(model, width, height) as renderer:
        frames = [renderer.render(data, cam.name) for cam in scene.cameras]
    T_bev_world = invert_transform(scene.T_world_bev)
    return [CameraView(f.rgb, f.depth, f.K, compose(T_bev_world, f.T_world_cam), f.name) for f in frames]


@nb.njit(cache=True, nogil=True, fastmath=True)
def _stream(depth, rgb):
    """The memory floor: one vectorised pass reading every depth value and RGB byte."""
    d = depth.ravel()
    c = rgb.ravel()
    acc = np.float32(0.0)
    for i in range(d.shape[0]):
        acc += d[i]
    total = np.uint32(0)
    for i in range(c.shape[0]):
        total += np.uint32(c[i])
    return acc + total


def bev_numpy_plain(views, grid):
    """The plain vectorised-numpy BEV a user would write: lift all points, sort by z, last write wins."""
    points, colors = [], []
    for v in views:
        h, w = v.depth.shape
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        K_inv = np.linalg.inv(v.K).astype(np.float32)
        rays = np.stack([uu, vv, np.ones_like(uu)], -1) @ K_inv.T
        cam = rays * v.depth[..., None]
        points.append(
            (cam @ v.T_bev_cam[:3, :3].T.astype(np.float32) + v.T_bev_cam[:3, 3].astype(np.float32)).reshape(-1, 3)
        )
        colors.append(v.rgb.reshape(-1, 3))
        points[-1][~(v.depth.reshape(-1) > 0)] = np.nan
    p, c = np.concatenate(points), np.concatenate(colors)
    half, res = grid.extent / 2, grid.resolution
    col = np.floor((p[:, 0] + half) * (res / grid.extent))
    row = np.floor((half - p[:, 1]) * (res / grid.extent))
    ok = (col >= 0) & (col < res) & (row >= 0) & (row < res) & (p[:, 2] >= grid.z_min) & (p[:, 2] < grid.z_max)
    cell = (row[ok] * res + col[ok]).astype(np.int64)
    z, c = p[ok, 2], c[ok]
    order = np.argsort(z, kind="stable")
    height = np.full(res * res, np.nan, np.float32)
    rgb = np.zeros((res * res, 3), np.uint8)
    height[cell[order]] = z[order]
    rgb[cell[order]] = c[order]
    return rgb.reshape(res, res, 3), height.reshape(res, res)


def spectrum_reference(K, T, height, width, d_min, d_max, M):
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    pix = np.stack([u, v, np.ones_like(u)], -1).astype(np.float64)
    d = lid_depths(d_min, d_max, M)
    cam = np.einsum("ij,hwj->hwi", np.linalg.inv(K), pix)[:, :, None, :] * d[None, None, :, None]
    return (np.einsum("ij,hwmj->hwmi", T[:3, :3], cam) + T[:3, 3]).astype(np.float32)


def drop_static_python(t, p, q, v_std, omega_std, eps):
    keep, tau = [0], [0.0]
    for i in range(1, len(t)):
        j = keep[-1]
        dt = max(
            max(np.linalg.norm(p[i, a] - p[j, a]) / v_std, rotation_angle(q[i, a], q[j, a]) / omega_std)
            for a in range(p.shape[1])
        )
        if dt >= eps:
            keep.append(i)
            tau.append(tau[-1] + dt)
    return np.array(tau), np.array(keep)


def trajectory(n=1000, arms=2, seed=0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.02, 0.05, n))
    t -= t[0]
    p = np.cumsum(rng.normal(scale=0.002, size=(n, arms, 3)), axis=0)
    p[n // 3 : n // 3 + 100] = p[n // 3]  # a pause
    rotvec = np.cumsum(rng.normal(scale=0.01, size=(n, arms, 3)), axis=0)
    q = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(n, arms, 4)
    g = np.clip(np.cumsum(rng.normal(scale=0.05, size=(n, arms)), axis=0), 0, 1)
    return t, p, q, g


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args(argv)
    R = args.repeats
    rows = []

    views = rendered_views()
    grid = BevGrid()
    fused = median_ms(lambda: bev_from_views(views, grid), R)
    plain = median_ms(lambda: bev_numpy_plain(views, grid), max(5, R // 5), warmup=1)
    strict = median_ms(lambda: bev_from_views_reference(views, grid), max(3, R // 10), warmup=1)
    floor = median_ms(lambda: [_stream(v.depth, v.rgb) for v in views], R)
    rows.append(
        ("BEV, 3 views 480x640 -> 224^2 (fused kernel)", fused, plain, "plain numpy: argsort z, last write wins")
    )
    rows.append(("  same, vs the strict test reference", fused, strict, "numpy lexsort (cell, z, colour)"))
    rows.append(("  memory floor: one pass over depth + RGB", floor, fused, "fused kernel / floor"))

    small = [CameraView(v.rgb[::2, ::2].copy(), None, v.K, v.T_bev_cam, v.name) for v in views]
    K224 = np.array([[200.0, 0, 111.5], [0, 200.0, 111.5], [0, 0, 1]])
    spec = median_ms(
        lambda: [vertex_spectrum(K224, v.T_bev_cam, 224, 224, 0.2, 2.5, 32) for v in small], max(5, R // 5)
    )
    spec_ref = median_ms(
        lambda: [spectrum_reference(K224, v.T_bev_cam, 224, 224, 0.2, 2.5, 32) for v in small], max(3, R // 10), 1
    )
    rows.append(("vertex spectrum, 3 views 224^2, M=32 (58 MB out)", spec, spec_ref, "einsum reference"))

    t, p, q, g = trajectory()
    keep = median_ms(lambda: normalize_timeline(t, p, q, 0.1, 0.5, "keep"), R)
    drop = median_ms(lambda: normalize_timeline(t, p, q, 0.1, 0.5, "drop"), R)
    drop_ref = median_ms(lambda: drop_static_python(t, p, q, 0.1, 0.5, 0.01), 3, 1)
    tau, kept = normalize_timeline(t, p, q, 0.1, 0.5, "keep")
    queries = np.linspace(0, tau[-1], 5000)
    res = median_ms(lambda: resample(tau, p, q, g, queries), max(5, R // 5))
    rows.append(("normalize_timeline keep, 2 arms x 1000 frames", keep, drop_ref, "Python drop loop"))
    rows.append(("normalize_timeline drop, 2 arms x 1000 frames", drop, drop_ref, "Python drop loop"))
    rows.append(("resample 5000 queries, 2 arms x 1000 knots", res, None, ""))

    print(f"one core, median of {R} repeats (references fewer); ratio = reference / measured\n")
    _common.print_table(
        ["measurement", "ms", "reference ms", "ratio", "reference"],
        [
            (name, f"{ms:.3f}", "" if ref is None else f"{ref:.2f}", "" if ref is None else f"{ref / ms:.1f}", what)
            for name, ms, ref, what in rows
        ],
        numeric=[False, True, True, True, False],
    )
    print(
        f"\nthroughput: BEV {1e3 / fused:.0f} frames/s; normalize_timeline drop {1000 / drop * 1e3:,.0f} frames/s; "
        f"resample {5000 / res * 1e3:,.0f} queries/s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
