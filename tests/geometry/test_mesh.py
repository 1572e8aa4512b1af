"""Mesh rasterisation against closed forms: a box's depth in a pinhole camera, its slab over the BEV grid,
and a triangle clipped at the near plane."""

import numpy as np
import pytest

from dexbev.geometry import BevGrid, look_at
from dexbev.geometry.mesh import mesh_bev, mesh_depth


def box(lo, hi):
    """A closed axis-aligned box as (vertices, faces)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


K = np.array([[100.0, 0.0, 63.5], [0.0, 100.0, 47.5], [0.0, 0.0, 1.0]])


def test_a_box_face_seen_head_on_has_its_plane_depth_and_its_projected_outline():
    v, f = box([-0.1, -0.05, 1.0], [0.1, 0.05, 1.2])  # camera frame: the near face is the plane z = 1
    depth = mesh_depth(v, f, K, np.eye(4), (96, 128))
    u, w = np.meshgrid(np.arange(128), np.arange(96))
    inside = (np.abs((u - 63.5) / 100.0) < 0.1 - 1e-6) & (np.abs((w - 47.5) / 100.0) < 0.05 - 1e-6)
    np.testing.assert_allclose(depth[inside], 1.0, atol=1e-6)
    outside = (np.abs((u - 63.5) / 100.0) > 0.1 + 0.01) | (np.abs((w - 47.5) / 100.0) > 0.05 + 0.01)
    assert np.all(depth[outside] == 0)


def test_an_oblique_view_gives_the_depth_of_the_ray_plane_intersection():
    v, f = box([-0.2, -0.2, -0.01], [0.2, 0.2, 0.0])  # a slab whose top is the plane z = 0 (world frame)
    T_world_cam = look_at([0.5, -0.3, 0.8], [0.0, 0.0, 0.0])
    depth = mesh_depth(v, f, K, np.linalg.inv(T_world_cam), (96, 128))
    hit = depth > 0
    assert hit.sum() > 500
    u, w = np.meshgrid(np.arange(128), np.arange(96))
    rays_cam = np.stack([(u - K[0, 2]) / K[0, 0], (w - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    rays = rays_cam @ T_world_cam[:3, :3].T
    t = -T_world_cam[2, 3] / rays[..., 2]  # z-depth along the camera axis is t, since rays_cam has z = 1
    on_top = (
        hit
        & (np.abs(T_world_cam[0, 3] + t * rays[..., 0]) < 0.19)
        & (np.abs(T_world_cam[1, 3] + t * rays[..., 1]) < 0.19)
    )
    np.testing.assert_allclose(depth[on_top], t[on_top], rtol=1e-5)


def test_triangles_through_the_near_plane_are_clipped_not_dropped():
    # One big triangle from behind the camera to far in front of it covers the image's centre.
    v = np.array([[-5.0, -5.0, -1.0], [5.0, -5.0, 3.0], [0.0, 5.0, 3.0]])
    depth = mesh_depth(v, np.array([[0, 1, 2]]), K, np.eye(4), (96, 128))
    assert depth[48, 64] > 0
    # The plane through the three corners, met by the ray of pixel (64, 48) (z = 1 along it: depth = t).
    n = np.cross(v[1] - v[0], v[2] - v[0])
    ray = np.array([(64 - K[0, 2]) / K[0, 0], (48 - K[1, 2]) / K[1, 1], 1.0])
    assert depth[48, 64] == pytest.approx(n @ v[0] / (n @ ray), rel=1e-5)


def test_the_bev_slab_of_a_box_is_its_top_and_bottom_over_exactly_its_cells():
    grid = BevGrid(extent=1.0, resolution=100)
    v, f = box([-0.105, 0.0, 0.2], [0.095, 0.3, 0.45])  # cell edges every 1 cm; x and y edges mid-cell
    top, bottom = mesh_bev(v, f, grid)
    xc, yc = grid.cell_centers()
    inside = (xc > -0.105) & (xc < 0.095) & (yc > 0.0) & (yc < 0.3)
    np.testing.assert_allclose(top[inside], 0.45, atol=1e-6)
    np.testing.assert_allclose(bottom[inside], 0.2, atol=1e-6)
    # Only the cells whose centre is inside, plus the ring of cells the box's corner vertices fall in.
    grown = inside.copy()
    grown[1:] |= inside[:-1]
    grown[:-1] |= inside[1:]
    grown[:, 1:] |= grown[:, :-1].copy()
    grown[:, :-1] |= grown[:, 1:].copy()
    covered = ~np.isnan(top)
    assert np.all(covered[inside]) and not np.any(covered & ~grown)


def test_bad_meshes_are_refused():
    with pytest.raises(ValueError, match="faces"):
        mesh_depth(np.zeros((3, 3)), np.array([[0, 1, 3]]), K, np.eye(4), (8, 8))
    with pytest.raises(ValueError, match=r"\(V, 3\)"):
        mesh_bev(np.zeros((3, 2)), np.array([[0, 1, 2]]), BevGrid())
