import numpy as np
import pytest

from dexbev.geometry import BevGrid, CameraView, bev_consistency, bev_from_views, render_bev
from dexbev.geometry.reference import bev_from_views_reference, render_bev_reference
from dexbev.sim.tabletop import orbit_camera
from tests.helpers import box_scene, render_scene, views_in_bev

GRID = BevGrid()  # 1.5 m, 224 cells
S = 1.5 / 224


def cell_centre(row, col, grid=GRID):
    return -grid.extent / 2 + (col + 0.5) * grid.cell_size, grid.extent / 2 - (row + 0.5) * grid.cell_size


def one_point(x, y, z, color=(10, 20, 30), grid=GRID):
    return render_bev(np.array([[x, y, z]]), np.array([color], np.uint8), grid)


@pytest.mark.parametrize("row, col", [(0, 0), (0, 223), (223, 0), (111, 112), (57, 190)])
def test_point_lands_in_its_computed_pixel(row, col):
    x, y = cell_centre(row, col)
    # docs/design.md#conventions, written out: col = floor((x + E/2)/s), row = floor((E/2 - y)/s).
    assert (int(np.floor((x + 0.75) / S)), int(np.floor((0.75 - y) / S))) == (col, row)
    bev = one_point(x, y, 0.2)
    assert np.argwhere(bev.occupancy).tolist() == [[row, col]]
    assert bev.rgb[row, col].tolist() == [10, 20, 30]
    np.testing.assert_allclose(bev.vertex[row, col], [x, y, 0.2], atol=1e-6)
    assert GRID.cell_of(x, y) == (row, col)


def test_plus_y_points_up_the_image_and_plus_x_right():
    up, down = one_point(0.0, 0.5, 0.1), one_point(0.0, -0.5, 0.1)
    right = one_point(0.5, 0.0, 0.1)
    assert np.argwhere(up.occupancy)[0, 0] < 112 < np.argwhere(down.occupancy)[0, 0]
    assert np.argwhere(right.occupancy)[0, 1] > 112
    # The origin is the corner shared by the four centre cells: (0, 0) falls in row 112, col 112.
    assert np.argwhere(one_point(0.0, 0.0, 0.1).occupancy).tolist() == [[112, 112]]


def test_highest_point_wins_in_any_order():
    x, y = cell_centre(80, 150)
    pts = np.array([[x, y, 0.05], [x + S / 4, y, 0.30], [x, y - S / 4, 0.10]])
    cols = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    for perm in ([0, 1, 2], [2, 1, 0], [1, 0, 2]):
        bev = render_bev(pts[perm], cols[perm], GRID)
        r, c = 80, 150
        assert bev.rgb[r, c].tolist() == [0, 255, 0]
        assert bev.height[r, c] == pytest.approx(0.30, abs=1e-6)
        assert bev.occupancy.sum() == 1


def test_out_of_range_points_are_dropped_and_edges_follow_the_half_open_rule():
    grid = BevGrid(extent=1.5, resolution=224, z_min=0.0, z_max=0.5)
    cases = {
        (0.75, 0.0, 0.1): False,  # x = +E/2 is outside (col 224)
        (-0.75, 0.0, 0.1): True,  # x = -E/2 is col 0
        (0.0, 0.76, 0.1): False,
        (0.0, 0.0, 0.5): False,  # z = z_max is outside [z_min, z_max)
        (0.0, 0.0, 0.0): True,  # z = z_min is inside
        (0.0, 0.0, -0.01): False,
        (np.nan, 0.0, 0.1): False,
    }
    for point, kept in cases.items():
        assert one_point(*point, grid=grid).occupancy.any() == kept, point


def test_empty_cells_hold_the_documented_values():
    bev = one_point(0.0, 0.0, 0.1)
    empty = ~bev.occupancy
    assert empty.sum() == 224 * 224 - 1
    assert (bev.rgb[empty] == 0).all()
    assert np.isnan(bev.height[empty]).all() and np.isnan(bev.vertex[empty]).all()
    assert bev.rgb.dtype == np.uint8 and bev.height.dtype == np.float32 and bev.vertex.dtype == np.float32


def test_render_bev_matches_the_numpy_reference(rng):
    pts = rng.uniform(-0.9, 0.9, (200_000, 3)).astype(np.float32)
    pts[::97] = np.nan
    cols = rng.integers(0, 256, pts.shape, dtype=np.uint8)
    fast, ref = render_bev(pts, cols, GRID), render_bev_reference(pts, cols, GRID)
    np.testing.assert_array_equal(fast.occupancy, ref.occupancy)
    np.testing.assert_array_equal(fast.rgb, ref.rgb)
    np.testing.assert_allclose(fast.height, ref.height, atol=1e-6)


@pytest.fixture(scope="module")
def rendered_box_views():
    cams = [orbit_camera("a", (0, 0, 0), 20, 60, 1.6, 70), orbit_camera("b", (0, 0, 0), 170, 60, 1.6, 70)]
    scene = box_scene(cams, 640, 480)
    _, frames = render_scene(scene, 640, 480)
    return views_in_bev(scene, frames)


def test_fused_views_agree_with_the_reference_on_rendered_depth(rendered_box_views):
    views = rendered_box_views
    fast, ref = bev_from_views(views, GRID), bev_from_views_reference(views, GRID)
    agreement = bev_consistency(fast, ref)
    assert agreement.iou > 0.999
    assert agreement.height_p95 < 1e-6 and agreement.height_mae < 1e-6
    # Each cell's colour belongs to a point within float32 rounding of that cell's highest point.
    pts = np.concatenate([v.vertex_map().reshape(-1, 3) for v in views]).astype(np.float64)
    cols = np.concatenate([v.rgb.reshape(-1, 3) for v in views])
    ok = np.isfinite(pts).all(1) & (pts[:, 2] >= GRID.z_min) & (pts[:, 2] < GRID.z_max)
    row, col = GRID.cell_of(pts[ok, 0], pts[ok, 1])
    inside = row >= 0
    cell = (row * 224 + col)[inside]
    z, c = pts[ok][inside, 2], cols[ok][inside]
    top = np.full(224 * 224, -np.inf)
    np.maximum.at(top, cell, z)
    near_top = z >= top[cell] - 1e-5
    code = lambda cells, rgb: (
        cells * (1 << 24) + (rgb[:, 0].astype(np.int64) << 16) + (rgb[:, 1].astype(np.int64) << 8) + rgb[:, 2]
    )  # noqa: E731
    occupied = np.flatnonzero(fast.occupancy.ravel())
    chosen = code(occupied, fast.rgb.reshape(-1, 3)[occupied])
    candidates = code(cell[near_top], c[near_top])
    assert np.isin(chosen, candidates).mean() > 0.999


def test_bev_is_view_invariant(rendered_box_views):
    a, b = (bev_from_views([v], GRID) for v in rendered_box_views)
    whole = bev_consistency(a, b)
    assert whole.iou >= 0.8, whole
    objects = BevGrid(z_min=0.01, z_max=1.0)  # boxes only, no floor
    a, b = (bev_from_views([v], objects) for v in rendered_box_views)
    boxes = bev_consistency(a, b)
    assert boxes.iou >= 0.8, boxes
    assert boxes.height_p95 < 0.02, boxes


def test_bev_consistency_closed_form():
    grid = BevGrid(extent=1.0, resolution=4)
    a = render_bev(np.array([[-0.4, 0.4, 0.1], [0.1, 0.1, 0.2]]), np.zeros((2, 3), np.uint8), grid)
    b = render_bev(np.array([[-0.4, 0.4, 0.15], [0.4, -0.4, 0.2]]), np.zeros((2, 3), np.uint8), grid)
    c = bev_consistency(a, b)
    assert (c.cells_a, c.cells_b, c.cells_both) == (2, 2, 1)
    assert c.iou == pytest.approx(1 / 3)
    assert c.height_mae == pytest.approx(0.05, abs=1e-6)
    with pytest.raises(ValueError, match="different grids"):
        bev_consistency(a, render_bev(np.zeros((1, 3)), np.zeros((1, 3), np.uint8), BevGrid()))


def test_bad_grid_and_inputs_are_refused():
    with pytest.raises(ValueError, match="z_min < z_max"):
        BevGrid(z_min=1.0, z_max=0.0)
    with pytest.raises(ValueError, match="extent"):
        BevGrid(extent=0.0)
    with pytest.raises(ValueError, match="colors"):
        render_bev(np.zeros((3, 3)), np.zeros((2, 3), np.uint8))
    rgb_only = CameraView(np.zeros((4, 4, 3), np.uint8), None, np.eye(3), np.eye(4), "rgb_only")
    with pytest.raises(ValueError, match="no view has depth"):
        bev_from_views([rgb_only])
