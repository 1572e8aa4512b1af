"""The SE(2) turn of the whole BEV scene (``bev_rotate_deg``) against closed forms: numpy's quarter turn of the
images, scipy's rotations for the poses, and the base frame, in which nothing may change."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from dexbev.policies.flow.augment import augment_batch, rotate_scene
from dexbev.policies.flow.transforms import change_frame, invert, rot6d_to_matrix
from tests.policies.test_augment_and_backbones import _scene


def _with_bev_vertex(batch, R, cell):
    centre = (torch.arange(R) + 0.5) * cell - R * cell / 2
    vertex = torch.stack([centre[None].expand(R, R), -centre[:, None].expand(R, R)], -1)
    vertex = torch.cat([vertex.expand(batch["bev_height"].shape + (2,)), batch["bev_height"][..., None]], -1)
    vertex[torch.isnan(batch["bev_height"])] = float("nan")
    return {**batch, "bev_vertex": vertex.half(), "bev_robot": torch.stack([batch["bev_height"]] * 2, -1).half()}


def _turned(points, theta):
    points = np.asarray(points, np.float64)
    return Rotation.from_euler("z", theta).apply(points.reshape(-1, 3)).reshape(points.shape)


def test_a_quarter_turn_turns_the_images_as_numpy_does_and_every_pose_as_scipy_does():
    R, cell = 16, 0.05
    batch, _, _ = _scene(R=R, cell=cell)
    batch["bev_height"] = batch["bev_height"] + torch.rand(batch["bev_height"].shape)  # distinct where seen
    batch = _with_bev_vertex(batch, R, cell)
    out = rotate_scene(batch, torch.full((len(batch["proprio"]),), math.pi / 2), cell)
    for key in ("bev_rgb", "bev_height", "bev_robot"):  # a quarter turn maps cells onto cells: nothing is lost
        np.testing.assert_array_equal(out[key].numpy(), np.rot90(batch[key].numpy(), k=1, axes=(1, 2)))
    # The BEV vertex map is the new grid's cell centres and the turned heights, as a BEV built from the turned scene.
    rebuilt = _with_bev_vertex({**batch, "bev_height": out["bev_height"]}, R, cell)["bev_vertex"]
    np.testing.assert_array_equal(out["bev_vertex"].numpy(), rebuilt.numpy())
    turn = Rotation.from_euler("z", math.pi / 2)
    for i in range(len(batch["proprio"])):
        np.testing.assert_allclose(out["proprio"][i, :3], turn.apply(batch["proprio"][i, :3].double()), atol=1e-6)
        expected = turn.as_matrix() @ rot6d_to_matrix(batch["actions"][i, :, 3:9]).double().numpy()
        np.testing.assert_allclose(rot6d_to_matrix(out["actions"][i, :, 3:9]), expected, atol=1e-6)
        np.testing.assert_allclose(out["T_bev_base"][i, :3, :3], turn.as_matrix(), atol=1e-6)
        np.testing.assert_allclose(out["T_bev_base"][i, :3, 3], turn.apply([-0.5, 0.1, 0.0]), atol=1e-6)
        np.testing.assert_allclose(
            out["front.vertex"][i].float().numpy(), _turned(batch["front.vertex"][i].float(), math.pi / 2), atol=2e-3
        )
    assert not out["object_state"][:, 9:].any() and not out["actions"][..., 10:].any()  # empty slots stay empty
    torch.testing.assert_close(out["front.rgb"], batch["front.rgb"])  # the camera turned with the scene


@pytest.mark.parametrize("seed", [0, 1])
def test_a_random_turn_keeps_the_tcp_on_its_cell_and_the_arm_unchanged_in_its_base_frame(seed):
    R, cell = 32, 0.02
    batch, rows, cols = _scene(R=R, cell=cell)
    out = augment_batch(batch, {"bev_rotate_deg": 20}, cell, torch.Generator().manual_seed(seed))
    turned = 0
    for i in range(len(rows)):
        # The turn the augmentation drew, read back from the base pose; scipy turns the TCP by it.
        theta = math.atan2(out["T_bev_base"][i, 1, 0], out["T_bev_base"][i, 0, 0])
        assert abs(theta) <= math.radians(20) + 1e-6
        turned += abs(theta) > math.radians(1)
        tcp = _turned(batch["proprio"][i, :3].double(), theta)
        np.testing.assert_allclose(out["proprio"][i, :3], tcp, atol=1e-6)
        np.testing.assert_allclose(out["object_state"][i, :3], tcp, atol=1e-6)  # the cube sat at the TCP
        # Every cell the occupied cell went to lies within one cell of the turned TCP (nearest-cell resampling).
        occupied = torch.nonzero(torch.isfinite(out["bev_height"][i]))
        assert len(occupied) >= 1
        for r, c in occupied.tolist():
            centre = np.array([-R * cell / 2 + (c + 0.5) * cell, R * cell / 2 - (r + 0.5) * cell])
            assert np.linalg.norm(centre - tcp[:2]) <= cell * math.sqrt(2) + 1e-6
            assert out["bev_rgb"][i, r, c, 0] == 200 and out["bev_height"][i, r, c] == pytest.approx(0.1)
    assert turned >= 3
    torch.testing.assert_close(
        change_frame(out["actions"], invert(out["T_bev_base"]))[..., :10],
        change_frame(batch["actions"], invert(batch["T_bev_base"]))[..., :10],
        atol=1e-5,
        rtol=0,
    )


def test_a_turn_and_its_inverse_give_the_metric_quantities_back():
    batch, _, _ = _scene()
    theta = torch.linspace(-0.3, 0.3, len(batch["proprio"]))
    back = rotate_scene(rotate_scene(batch, theta, 0.05), -theta, 0.05)
    for key in ("proprio", "actions", "T_bev_base", "object_state", "front.T_bev_cam"):
        torch.testing.assert_close(back[key].float(), batch[key].float(), atol=1e-5, rtol=0)
