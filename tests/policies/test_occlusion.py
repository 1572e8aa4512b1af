"""Occlusion augmentation and the BEV image's extra channels, against closed forms."""

import numpy as np
import pytest
import torch

from dexbev.geometry import BevGrid
from dexbev.policies.flow.bev_input import bev_input, bev_input_channels
from dexbev.policies.flow.occlusion import hide_cells, occlusion_masks, shadow_mask

GRID = BevGrid(extent=0.6, resolution=128)


def _column(x: float, y: float, bottom: float, top: float) -> torch.Tensor:
    """A robot slab (1, R, R, 2) holding one cell's column between ``bottom`` and ``top``."""
    R = GRID.resolution
    slab = torch.full((1, R, R, 2), float("nan"))
    (row,), (col,) = GRID.cell_of([x], [y])
    slab[0, row, col] = torch.tensor([top, bottom])
    return slab


def test_a_columns_shadow_is_its_central_projection_onto_the_ground():
    # A column at x = 0.1 from z = 0.1 to 0.2, seen from (0, 0, 1): its shadow on z = 0 spans x = 0.1 / (1 - z),
    # from 0.111 to 0.125, at y = 0 (the column's cell is 4.7 mm wide; the mask grows by one cell).
    hidden = shadow_mask(_column(0.1, 0.0, 0.1, 0.2), torch.zeros(1), torch.tensor([[0.0, 0.0, 1.0]]), 0.6, 24)[0]
    xc, yc = GRID.cell_centers()
    s = GRID.cell_size
    assert hidden.any()
    xs, ys = xc[hidden.numpy()], yc[hidden.numpy()]
    assert xs.min() > 0.1 / 0.9 - 3 * s and xs.max() < 0.1 / 0.8 + 3 * s
    assert np.abs(ys).max() < 3 * s
    (row,), (col,) = GRID.cell_of([0.118], [0.0])
    assert hidden[row, col]
    # From straight above the column, the shadow is the column's own cell and its ring.
    above = shadow_mask(_column(0.1, 0.0, 0.1, 0.2), torch.zeros(1), torch.tensor([[0.1, 0.0, 1.0]]), 0.6, 24)[0]
    assert above.sum() <= 9


def test_occlusion_masks_follow_their_probabilities_and_hide_cells_as_unobserved():
    B, R = 64, GRID.resolution
    batch = {
        "bev_rgb": torch.full((B, R, R, 3), 200, dtype=torch.uint8),
        "bev_height": torch.zeros(B, R, R, dtype=torch.float16),
        "bev_robot": _column(0.0, 0.0, 0.0, 0.4).repeat(B, 1, 1, 1),
    }
    g = torch.Generator().manual_seed(0)
    assert occlusion_masks(batch, {}, 0.6, g) is None
    crop = occlusion_masks(batch, {"crop_p": 0.5, "crop_max": 0.4}, 0.6, g)
    per_sample = crop.float().mean(dim=(1, 2))
    assert 15 < int((per_sample > 0).sum()) < 49  # about half the samples
    assert per_sample.max() < 0.45  # a line cuts off at most about crop_max of the square
    shadow = occlusion_masks(batch, {"shadow_p": 1.0}, 0.6, g)
    assert bool((shadow.flatten(1).any(dim=1)).all())
    out = hide_cells(batch, shadow)
    assert torch.all(out["bev_rgb"][shadow] == 0) and torch.all(out["bev_rgb"][~shadow] == 200)
    assert torch.isnan(out["bev_height"][shadow]).all() and not torch.isnan(out["bev_height"][~shadow]).any()


def test_the_bev_image_carries_rgb_observed_and_the_robot_layer():
    R = 8
    rgb = torch.full((1, R, R, 3), 255, dtype=torch.uint8)
    robot = torch.full((1, R, R, 2), float("nan"))
    robot[0, 2, 3] = torch.tensor([0.5, 0.1])
    observed = torch.zeros(1, R, R, dtype=torch.bool)
    observed[0, :4] = True
    x = bev_input({"bev_rgb": rgb, "bev_robot": robot}, ("observed", "robot"), (-0.05, 1.0), observed)
    assert x.shape == (1, bev_input_channels(("observed", "robot")), R, R) == (1, 6, R, R)
    assert torch.all(x[0, :3] == 1.0)
    assert torch.equal(x[0, 3].bool(), observed[0])
    assert x[0, 4].sum() == 1 and x[0, 4, 2, 3] == 1
    assert torch.isclose(x[0, 5, 2, 3], torch.tensor((0.5 + 0.05) / 1.05))
    assert bev_input({"bev_rgb": rgb}, (), (0.0, 1.0), observed).shape[1] == 3


def test_the_robot_is_drawn_into_the_bev_where_it_is_on_top():
    from dexbev.policies.flow.bev_input import ROBOT_RGB, draw_robot

    R = 4
    bounds = torch.tensor([[-0.2, 0.2], [-0.2, 0.2], [-0.05, 1.0]])
    vertex = torch.full((1, R, R, 3), float("nan"))
    vertex[0, 0, 0] = torch.tensor([-0.15, 0.15, 0.02])  # a cube top the cameras saw
    vertex[0, 1, 1] = torch.tensor([-0.05, 0.05, 0.00])  # table
    robot = torch.full((1, R, R, 2), float("nan"))
    robot[0, 0, 0] = torch.tensor([0.01, 0.0])  # under the cube top: not drawn
    robot[0, 1, 1] = torch.tensor([0.2, 0.1])  # above the table: drawn
    robot[0, 3, 3] = torch.tensor([0.3, 0.1])  # where no camera saw anything: drawn
    robot[0, 2, 2] = torch.tensor([1.2, 1.1])  # above the RoI's height range: not drawn
    rgb = torch.full((1, R, R, 3), 200, dtype=torch.uint8)
    out = draw_robot({"bev_vertex": vertex, "bev_rgb": rgb, "bev_robot": robot}, bounds)
    v = out["bev_vertex"][0]
    assert torch.equal(v[0, 0], vertex[0, 0, 0]) and torch.all(out["bev_rgb"][0, 0, 0] == 200)
    assert torch.allclose(v[1, 1], torch.tensor([-0.05, 0.05, 0.2])) and torch.all(out["bev_rgb"][0, 1, 1] == ROBOT_RGB)
    assert torch.allclose(v[3, 3], torch.tensor([0.15, -0.15, 0.3]))  # the cell's centre, from the RoI
    assert torch.isnan(v[2, 2]).all()
    # Drawn under what the cameras saw: the hand over the cube leaves the cube, over the table it is drawn.
    robot[0, 0, 0] = torch.tensor([0.08, 0.06])  # the closing hand above the cube top
    over = draw_robot({"bev_vertex": vertex, "bev_rgb": rgb, "bev_robot": robot}, bounds)
    under = draw_robot({"bev_vertex": vertex, "bev_rgb": rgb, "bev_robot": robot}, bounds, under=True)
    assert torch.all(over["bev_rgb"][0, 0, 0] == ROBOT_RGB)
    assert torch.isclose(over["bev_vertex"][0, 0, 0, 2], torch.tensor(0.08))
    assert torch.all(under["bev_rgb"][0, 0, 0] == 200) and torch.equal(under["bev_vertex"][0, 0, 0], vertex[0, 0, 0])
    assert torch.equal(under["bev_vertex"][0, 1, 1], over["bev_vertex"][0, 1, 1])  # the table cell: drawn either way
    assert torch.equal(under["bev_vertex"][0, 3, 3], over["bev_vertex"][0, 3, 3])  # unseen: drawn either way


def test_a_virtual_camera_above_the_table_sees_the_square_its_field_of_view_allows():
    from dexbev.policies.flow.occlusion import DEFAULTS, frustum_mask

    cfg = {**DEFAULTS, "shadow_fov_deg": (60.0, 60.0), "shadow_target_m": 0.0, "shadow_roll_deg": 0.0}
    eye = torch.tensor([[0.0, -1e-3, 1.0]])  # all but straight down at the origin, 1 m up
    seen = frustum_mask(eye, torch.zeros(1), 100, 2.0, cfg, torch.Generator().manual_seed(0))[0]
    half = np.tan(np.radians(30.0))  # 0.577 m either side at 1 m
    grid = BevGrid(extent=2.0, resolution=100)
    xc, yc = grid.cell_centers()
    inside = (np.abs(xc) < half - 0.02) & (np.abs(yc) < half - 0.02)
    outside = (np.abs(xc) > half + 0.02) | (np.abs(yc) > half + 0.02)
    assert seen.numpy()[inside].all() and not seen.numpy()[outside].any()


def test_unobserved_cells_are_filled_as_the_ground_and_a_moved_shadow_then_changes_nothing():
    from dexbev.policies.flow.bev_input import fill_ground

    R, extent = 8, 0.4
    bounds = torch.tensor([[-0.2, 0.2], [-0.2, 0.2], [-0.05, 1.0]])
    xc, yc = BevGrid(extent=extent, resolution=R).cell_centers()  # the reference cell centres
    table = torch.tensor([200, 190, 180], dtype=torch.uint8)
    vertex = torch.stack([torch.tensor(xc), torch.tensor(yc), torch.full((R, R), 0.01)], -1)[None].float()
    rgb = table.expand(1, R, R, 3).clone()
    vertex[0, 2, 3, 2], rgb[0, 2, 3] = 0.05, torch.tensor([180, 20, 20], dtype=torch.uint8)  # a cube top
    rgb[0, 0, 0] = torch.tensor([100, 100, 100], dtype=torch.uint8)  # one odd table cell: the median ignores it

    def seen_by(hidden_cells):
        v, c = vertex.clone(), rgb.clone()
        for r, k in hidden_cells:
            v[0, r, k], c[0, r, k] = float("nan"), 0
        return {"bev_vertex": v, "bev_rgb": c}, torch.isfinite(v[..., 2])

    official, observed = seen_by([(5, 1), (5, 2), (6, 1)])  # one camera's shadow behind the cube...
    moved, moved_observed = seen_by([(1, 6), (1, 7), (3, 4)])  # ... and a moved camera's
    a, b = fill_ground(official, observed, bounds), fill_ground(moved, moved_observed, bounds)
    assert torch.allclose(a["bev_vertex"], vertex) and torch.allclose(b["bev_vertex"], vertex)
    assert torch.equal(a["bev_rgb"][0, 5, 1], table) and torch.equal(b["bev_rgb"][0, 3, 4], table)
    assert torch.equal(a["bev_rgb"], rgb) and torch.equal(b["bev_rgb"], rgb)  # the same BEV from both cameras
    nothing, none_seen = seen_by([(r, k) for r in range(R) for k in range(R)])
    empty = fill_ground(nothing, none_seen, bounds)
    assert torch.allclose(empty["bev_vertex"][..., 2], torch.tensor(-0.05))  # no ground seen: the RoI's floor


def _random_bev(seed: int, B: int = 5, R: int = 24, dtype=torch.float16) -> dict:
    """A batch of BEVs as the loader gives them: a table at one height with boxes on it, cells no camera saw, the
    robot layer over some of them, one sample that saw nothing."""
    rng = np.random.default_rng(seed)
    xc, yc = BevGrid(extent=0.4, resolution=R).cell_centers()
    z = np.full((B, R, R), 0.01) + rng.normal(0, 0.002, (B, R, R))
    z[:, 5:9, 5:9] += rng.uniform(0.03, 0.08, (B, 1, 1))  # a box
    z[rng.random((B, R, R)) < 0.3] = np.nan  # unseen
    z[-1] = np.nan
    vertex = np.stack([np.broadcast_to(xc, z.shape), np.broadcast_to(yc, z.shape), z], -1)
    vertex[np.isnan(z)] = np.nan
    top = np.where(rng.random((B, R, R)) < 0.4, rng.uniform(-0.1, 1.1, (B, R, R)), np.nan)
    robot = np.stack([top, top - 0.02], -1)
    rgb = rng.integers(0, 256, (B, R, R, 3)).astype(np.uint8)
    rgb[np.isnan(z)] = 0
    return {
        "bev_vertex": torch.from_numpy(vertex).to(dtype),
        "bev_height": torch.from_numpy(z).to(dtype),
        "bev_robot": torch.from_numpy(robot).to(dtype),
        "bev_rgb": torch.from_numpy(rgb),
    }


@pytest.mark.parametrize("dtype", [torch.float16, torch.float32])
@pytest.mark.parametrize("under", [True, False])
def test_the_bev_filled_and_the_robot_drawn_in_one_pass_is_the_two_steps_bit_for_bit(under, dtype):
    from dexbev.policies.flow.bev_input import draw_robot, fill_and_draw, fill_ground, ground_height

    bounds = torch.tensor([[-0.2, 0.2], [-0.2, 0.2], [-0.05, 1.0]])
    for seed in range(3):
        obs = _random_bev(seed, dtype=dtype)
        observed = torch.isfinite(obs["bev_vertex"][..., 2])
        two_steps = draw_robot(fill_ground(obs, observed, bounds), bounds, under=under)  # each computes its ground
        ground = ground_height(obs["bev_vertex"][..., 2], float(bounds[2, 0]))
        one_pass = fill_and_draw(obs, observed, bounds, ground, under=under)
        for key in ("bev_vertex", "bev_rgb", "bev_height"):
            a, b = two_steps[key], one_pass[key]
            assert a.dtype == b.dtype, key
            if a.is_floating_point():  # the same values, NaN where the other has NaN
                assert torch.equal(a.isnan(), b.isnan()) and torch.equal(a.nan_to_num(7.0), b.nan_to_num(7.0)), key
            else:
                assert torch.equal(a, b), key
        assert (one_pass["bev_rgb"] == 153).all(-1).any()  # the robot was drawn somewhere


def test_the_median_colour_by_histogram_is_nanmedians():
    from dexbev.policies.flow.bev_input import median_colour

    rng = np.random.default_rng(4)
    rgb = torch.from_numpy(rng.integers(0, 256, (6, 16, 16, 3)).astype(np.uint8))
    where = torch.from_numpy(rng.random((6, 16, 16)) < 0.5)
    where[1] = False  # no cell chosen: 0
    where[2] = False
    where[2, 3, :4] = True  # an even count: the lower of the two middle values
    masked = rgb.float().masked_fill(~where[..., None], float("nan")).reshape(6, -1, 3)
    expected = torch.nan_to_num(masked.nanmedian(dim=1).values, nan=0.0)
    assert torch.equal(median_colour(rgb, where), expected)
    assert torch.equal(median_colour(rgb.float(), where), expected)  # float colours take nanmedian itself
