"""Mesh rasterisation against closed forms: a box's depth in a pinhole camera, its slab over the BEV grid,
and a triangle clipped at the near plane; against a brute-force scan of every pixel on random triangle soups; the
parts of a mesh moved against scipy's rotations."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.geometry import BevGrid, look_at
from dexbev.geometry.mesh import mesh_bev, mesh_depth, move_parts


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


def brute_force_raster(corners, shape):
    """The rasterisers' rule tested at every pixel centre for every triangle (numpy, no bounding boxes, spans or
    culling): the centres inside each triangle ``((x, y, value) x 3)`` and the pixels of its corners; the min and
    max of the interpolated value, inf / -inf where none."""
    h, w = shape
    lo, hi = np.full(shape, np.inf), np.full(shape, -np.inf)
    cols, rows = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    for (x0, y0, v0), (x1, y1, v1), (x2, y2, v2) in corners:
        for px, py, val in ((x0, y0, v0), (x1, y1, v1), (x2, y2, v2)):
            c, r = int(np.floor(px + 0.5)), int(np.floor(py + 0.5))
            if 0 <= c < w and 0 <= r < h:
                lo[r, c], hi[r, c] = min(lo[r, c], val), max(hi[r, c], val)
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12:
            continue
        inv = 1.0 / area
        b0 = ((x1 - cols) * (y2 - rows) - (x2 - cols) * (y1 - rows)) * inv
        b1 = ((x2 - cols) * (y0 - rows) - (x0 - cols) * (y2 - rows)) * inv
        b2 = 1.0 - b0 - b1
        inside = (b0 >= -1e-9) & (b1 >= -1e-9) & (b2 >= -1e-9)
        val = b0 * v0 + b1 * v1 + b2 * v2
        lo[inside], hi[inside] = np.minimum(lo[inside], val[inside]), np.maximum(hi[inside], val[inside])
    return lo, hi


def triangle_soup(seed, n_vertices=90):
    """Large, thin, axis-aligned, degenerate and small triangles."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(-0.8, 0.8, size=(n_vertices, 3))
    v[:30, 1] = np.round(v[:30, 1], 1)  # triangles with horizontal edges (a zero slope along rows)
    v[30:40, 0] = v[30, 0]  # and vertical ones
    v[40:45] = v[45]  # and degenerate ones
    v[60:, :2] *= 0.03  # and small ones
    return v, rng.integers(0, n_vertices, size=(300, 3))


@pytest.mark.parametrize("seed", range(4))
def test_the_bev_raster_covers_exactly_the_centres_a_scan_of_every_cell_finds(seed):
    """Triangles partly and wholly outside the grid: the scan of each row's span and the kernel's bounding boxes
    find the same cells and heights as testing every cell."""
    grid = BevGrid(extent=1.0, resolution=48)
    v, faces = triangle_soup(seed)
    top, bottom = mesh_bev(v, faces, grid)
    half, inv_s = grid.extent / 2, grid.resolution / grid.extent
    corners = [[((p[0] + half) * inv_s - 0.5, (half - p[1]) * inv_s - 0.5, p[2]) for p in v[f]] for f in faces]
    lo, hi = brute_force_raster(corners, (grid.resolution,) * 2)
    assert np.isfinite(top).sum() > 500
    np.testing.assert_array_equal(top, np.where(np.isfinite(hi), hi, np.nan).astype(np.float32))
    np.testing.assert_array_equal(bottom, np.where(np.isfinite(hi), lo, np.nan).astype(np.float32))


@pytest.mark.parametrize("seed", range(4))
def test_the_camera_raster_covers_exactly_the_pixels_a_scan_of_every_pixel_finds(seed):
    """In front of the camera, partly and wholly outside the image, beyond each of its sides: culling, spans and
    bounding boxes find the same pixels and depths as testing every pixel with every triangle."""
    v, faces = triangle_soup(seed)
    v[:, 2] = 1.0 + 0.5 * v[:, 2]  # 0.6-1.4 m in front
    v[:, :2] *= 0.4
    v[::7, 0] += 2.0  # some corners far to the right of the image, some far below it
    v[3::7, 1] += 1.5
    # Tiny triangles whose corners sit just inside and just beyond each edge's half pixel (drawn and culled).
    edge = [(sx, sy) for sx in (-0.6, -0.4, 127.4, 127.6) for sy in (10.0, 50.0)]
    edge += [(sx, sy) for sx in (20.0, 70.0) for sy in (-0.6, -0.4, 95.4, 95.6)]
    for sx, sy in edge:
        corners = [(sx, sy), (sx + 0.05 * np.sign(64 - sx), sy + 0.02), (sx, sy + 0.04 * np.sign(48 - sy))]
        faces = np.vstack([faces, len(v) + np.arange(3)])
        v = np.vstack([v, [((x - K[0, 2]) * 0.9 / K[0, 0], (y - K[1, 2]) * 0.9 / K[1, 1], 0.9) for x, y in corners]])
    depth = mesh_depth(v, faces, K, np.eye(4), (96, 128))
    screen = np.stack([K[0, 0] * v[:, 0] / v[:, 2] + K[0, 2], K[1, 1] * v[:, 1] / v[:, 2] + K[1, 2], 1.0 / v[:, 2]], 1)
    _, inv_hi = brute_force_raster([screen[f] for f in faces], (96, 128))
    assert (depth > 0).sum() > 1000 and (depth == 0).sum() > 1000
    np.testing.assert_array_equal(
        depth, np.where(inv_hi > 0, 1.0 / np.where(inv_hi > 0, inv_hi, 1.0), 0.0).astype(np.float32)
    )


def test_a_mesh_of_rigid_parts_is_moved_part_by_part():
    rng = np.random.default_rng(0)
    local = rng.normal(size=(50, 3))
    starts = np.array([0, 10, 10, 35, 50])  # one part holds no vertices
    rotations = Rotation.random(4, random_state=1)
    T = np.tile(np.eye(4), (4, 1, 1))
    T[:, :3, :3] = rotations.as_matrix()
    T[:, :3, 3] = rng.normal(size=(4, 3))
    moved = move_parts(local, starts, T)
    for k in range(4):
        part = slice(starts[k], starts[k + 1])
        np.testing.assert_allclose(moved[part], rotations[k].apply(local[part]) + T[k, :3, 3], atol=1e-12)
    for bad in (starts[:-1], np.array([0, 20, 10, 35, 50]), np.array([0, 10, 10, 35, 51])):
        with pytest.raises(ValueError, match="part bounds"):
            move_parts(local, bad, T)
