"""Training-time augmentation against closed forms, the pretrained-backbone file, and soft prompts."""

import numpy as np
import pytest
import torch

from dexbev.policies.flow import FlowPolicy, PolicyConfig
from dexbev.policies.flow.augment import augment_batch
from dexbev.policies.flow.transforms import change_frame, invert, rot6d_to_matrix


def _scene(n=6, R=16, cell=0.05):
    """BEV images with one occupied cell each, an arm whose TCP sits on that cell's centre, a base pose,
    a camera vertex map and camera pose."""
    g = torch.Generator().manual_seed(3)
    rows, cols = torch.randint(4, R - 4, (n,), generator=g), torch.randint(4, R - 4, (n,), generator=g)
    rgb = torch.zeros(n, R, R, 3, dtype=torch.uint8)
    height = torch.full((n, R, R), float("nan"))
    proprio = torch.zeros(n, 20)
    for i in range(n):
        rgb[i, rows[i], cols[i]] = 200
        height[i, rows[i], cols[i]] = 0.1
        proprio[i, 0] = -R * cell / 2 + (cols[i] + 0.5) * cell  # the cell centre: x right, y up
        proprio[i, 1] = R * cell / 2 - (rows[i] + 0.5) * cell
        proprio[i, 2:9] = torch.tensor([0.3, 1, 0, 0, 0, 1, 0])
    actions = proprio[:, None].repeat(1, 4, 1) + 0.01
    actions[..., 10:] = 0
    T_bev_base = torch.eye(4).repeat(n, 1, 1)
    T_bev_base[:, :3, 3] = torch.tensor([-0.5, 0.1, 0.0])
    vertex = torch.rand(n, 8, 8, 3, generator=g)
    vertex[:, 0, 0] = float("nan")
    return (
        {
            "bev_rgb": rgb,
            "bev_height": height,
            "proprio": proprio,
            "actions": actions,
            "arm_mask": torch.tensor([[True, False]] * n),
            "T_bev_base": T_bev_base,
            # An object at the TCP (identity rotation), then an absent one: another task's slot, all zeros.
            "object_state": torch.cat(
                [proprio[:, :3], torch.tensor([1.0, 0, 0, 0, 1, 0]).repeat(n, 1), torch.zeros(n, 9)], -1
            ),
            "front.rgb": torch.randint(0, 255, (n, 8, 8, 3), dtype=torch.uint8, generator=g),
            "front.vertex": vertex.half(),
            "front.K": torch.tensor([[10.0, 0, 3.5], [0, 10.0, 3.5], [0, 0, 1]]).repeat(n, 1, 1),
            "front.T_bev_cam": torch.eye(4).repeat(n, 1, 1),
        },
        rows,
        cols,
    )


def test_a_bev_shift_moves_the_image_and_every_metric_quantity_by_the_same_cells():
    cell, R = 0.05, 16
    batch, rows, cols = _scene(R=R, cell=cell)
    out = augment_batch(batch, {"bev_shift_m": 0.1}, cell, torch.Generator().manual_seed(0))
    moved = 0
    for i in range(len(rows)):
        (r,), (c,) = np.nonzero(out["bev_rgb"][i, :, :, 0].numpy())
        dx, dy = (c - cols[i].item()) * cell, -(r - rows[i].item()) * cell
        moved += (dx, dy) != (0, 0)
        assert abs(dx) <= 0.1 + 1e-9 and abs(dy) <= 0.1 + 1e-9
        assert out["bev_height"][i, r, c] == pytest.approx(0.1)
        assert int(torch.isnan(out["bev_height"][i]).sum()) == R * R - 1  # cells shifted in are empty
        # The TCP still sits on its cell's centre: proprio, actions, base, objects and camera moved alike.
        assert out["proprio"][i, 0].item() == pytest.approx(-R * cell / 2 + (c + 0.5) * cell, abs=1e-6)
        assert out["proprio"][i, 1].item() == pytest.approx(R * cell / 2 - (r + 0.5) * cell, abs=1e-6)
        d = torch.tensor([dx, dy, 0.0], dtype=torch.float32)
        torch.testing.assert_close(out["actions"][i, :, :3], batch["actions"][i, :, :3] + d)
        torch.testing.assert_close(out["T_bev_base"][i, :3, 3], batch["T_bev_base"][i, :3, 3] + d)
        torch.testing.assert_close(out["object_state"][i, :3], batch["object_state"][i, :3] + d)
        assert not out["object_state"][i, 9:].any()  # an absent object does not move into the scene
        torch.testing.assert_close(out["front.T_bev_cam"][i, :3, 3], d)
        torch.testing.assert_close(
            out["front.vertex"][i, 1, 1].float(), batch["front.vertex"][i, 1, 1].float() + d, atol=2e-3, rtol=0
        )
    assert moved >= 3
    assert torch.isnan(out["front.vertex"][:, 0, 0]).all()
    assert (out["actions"][..., 10:] == 0).all() and (out["proprio"][:, 10:] == 0).all()  # the empty slot stays empty
    # In each robot's base frame (the 2D ablation's), the arm's state is unchanged.
    torch.testing.assert_close(
        change_frame(out["proprio"], invert(out["T_bev_base"]))[:, :10],
        change_frame(batch["proprio"], invert(batch["T_bev_base"]))[:, :10],
        atol=1e-5,
        rtol=0,
    )


def test_a_view_shift_keeps_the_vertex_map_and_principal_point_with_the_pixels():
    batch, _, _ = _scene()
    out = augment_batch(batch, {"view_shift_px": 2}, 0.05, torch.Generator().manual_seed(1))
    for i in range(batch["proprio"].shape[0]):
        du = out["front.K"][i, 0, 2].item() - 3.5
        dv = out["front.K"][i, 1, 2].item() - 3.5
        assert abs(du) <= 2 and abs(dv) <= 2 and du == int(du) and dv == int(dv)
        du, dv = int(du), int(dv)
        # the pixel at (4, 4) came from (4 - dv, 4 - du), with its vertex
        assert torch.equal(out["front.rgb"][i, 4, 4], batch["front.rgb"][i, 4 - dv, 4 - du])
        assert torch.equal(out["front.vertex"][i, 4, 4], batch["front.vertex"][i, 4 - dv, 4 - du])
    assert torch.equal(out["proprio"], batch["proprio"])  # a view shift moves nothing metric


def test_hole_filling_is_a_max_filter_into_empty_cells_only():
    from scipy.ndimage import maximum_filter

    from dexbev.geometry import BevGrid, render_bev

    rng = np.random.default_rng(0)
    points = np.c_[rng.uniform(-0.5, 0.5, (300, 2)), rng.uniform(0, 0.3, 300)]
    colors = rng.integers(0, 255, (300, 3), dtype=np.uint8)
    sparse = render_bev(points, colors, BevGrid(1.0, 64, -0.05, 0.5, fill=0))
    filled = render_bev(points, colors, BevGrid(1.0, 64, -0.05, 0.5, fill=2))
    occupied = sparse.occupancy
    np.testing.assert_array_equal(filled.height[occupied], sparse.height[occupied])  # seen cells keep their point
    reference = maximum_filter(np.nan_to_num(sparse.height, nan=-np.inf), size=5, mode="constant", cval=-np.inf)
    reference = np.where(occupied, sparse.height, np.where(np.isinf(reference), np.nan, reference))
    np.testing.assert_allclose(filled.height, reference, equal_nan=True)
    assert filled.occupancy.sum() > 2 * occupied.sum()
    with pytest.raises(ValueError, match="fill"):
        BevGrid(fill=-1)


def test_a_pretrained_resnet_loads_from_a_local_file_and_nothing_else(tmp_path):
    import torchvision

    torch.manual_seed(0)
    source = torchvision.models.resnet18(weights=None)
    path = tmp_path / "resnet18.pt"
    torch.save(source.state_dict(), path)
    cfg = dict(
        encoder="dexbev",
        cameras=("front",),
        depth_cameras=("front",),
        bev=False,
        view_size=(32, 32),
        patch=16,
        width=32,
        chunk_steps=4,
        backbone="resnet18",
    )
    model = FlowPolicy(PolicyConfig(**cfg, backbone_weights=str(path)))
    torch.testing.assert_close(model.encoder.backbone[4][0].conv1.weight, source.layer1[0].conv1.weight)
    torch.testing.assert_close(model.encoder.backbone[6][1].conv2.weight, source.layer3[1].conv2.weight)
    fresh = FlowPolicy(PolicyConfig(**cfg))
    assert not torch.equal(fresh.encoder.backbone[0].weight, source.conv1.weight)
    g = torch.Generator().manual_seed(0)
    obs = {
        "proprio": torch.rand(2, 20),
        "task_id": torch.zeros(2, dtype=torch.int32),
        "front.rgb": torch.randint(0, 255, (2, 32, 32, 3), dtype=torch.uint8, generator=g),
        "front.vertex": torch.rand(2, 32, 32, 3, generator=g),
    }
    assert model.sample(obs).shape == (2, 4, 20)
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        FlowPolicy(PolicyConfig(**cfg, backbone_weights=str(tmp_path / "missing.pt")))
    torch.save({"weight": torch.zeros(3)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a ResNet-18"):
        FlowPolicy(PolicyConfig(**cfg, backbone_weights=str(tmp_path / "other.pt")))


def test_soft_prompts_are_chosen_by_the_embodiment():
    cfg = PolicyConfig(
        encoder="dexbev",
        bev=True,
        views=False,
        chunk_steps=4,
        width=32,
        bev_patch=8,
        channels=(8, 16),
        soft_prompts=2,
        embodiments=("panda", "ur5e"),
    )
    model = FlowPolicy(cfg).eval()
    assert "embodiment_id" in model.inputs
    R = 32
    obs = {
        "proprio": torch.zeros(1, 20),
        "task_id": torch.zeros(1, dtype=torch.int32),
        "bev_rgb": torch.zeros(1, R, R, 3, dtype=torch.uint8),
        "bev_vertex": torch.zeros(1, R, R, 3),
    }
    a = model.encoder({**obs, "embodiment_id": torch.tensor([0])})
    b = model.encoder({**obs, "embodiment_id": torch.tensor([1])})
    assert not torch.allclose(a, b)
    assert "embodiment_id" not in FlowPolicy(PolicyConfig(encoder="dexbev", bev=True, views=False, bev_patch=8)).inputs


def _two_camera_encoder(**knobs):
    cfg = PolicyConfig(
        encoder="dexbev",
        bev=True,
        views=True,
        cameras=("agentview", "wrist"),
        depth_cameras=("agentview", "wrist"),
        view_size=(32, 32),
        patch=8,
        bev_patch=8,
        chunk_steps=4,
        width=32,
        channels=(8, 16),
        fusion_latents=4,
        fusion_per_branch=True,
        bev_layers=("observed", "robot"),
        **knobs,
    )
    return FlowPolicy(cfg)


def _observation(B: int, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    obs = {
        "proprio": torch.zeros(B, 20),
        "task_id": torch.zeros(B, dtype=torch.int32),
        "bev_rgb": torch.randint(0, 255, (B, 32, 32, 3), generator=g, dtype=torch.uint8),
        "bev_vertex": torch.rand(B, 32, 32, 3, generator=g),
        "bev_robot": torch.full((B, 32, 32, 2), float("nan")),
    }
    for cam in ("agentview", "wrist"):
        obs[f"{cam}.rgb"] = torch.randint(0, 255, (B, 32, 32, 3), generator=g, dtype=torch.uint8)
        obs[f"{cam}.vertex"] = torch.rand(B, 32, 32, 3, generator=g)
    return obs


def test_view_dropout_leaves_a_dropped_camera_out_of_the_fusion_and_keeps_one():
    model = _two_camera_encoder(view_dropout=0.5)
    assert "bev_robot" in model.inputs
    encoder = model.encoder.train()
    views = [torch.zeros(400, 16, 32), torch.zeros(400, 16, 32)]
    torch.manual_seed(0)
    dropped = encoder._dropped_views(views).reshape(400, 2, 16)[..., 0]
    assert not dropped.all(dim=1).any()  # never both cameras
    assert 0.3 < dropped.float().mean() < 0.5  # each camera about half the time, less the kept ones
    # A sample whose agentview is dropped does not see what the agentview shows.
    obs, other = _observation(8), _observation(8, seed=1)
    changed = {**obs, "agentview.rgb": other["agentview.rgb"], "agentview.vertex": other["agentview.vertex"]}
    torch.manual_seed(3)
    a = encoder(obs)
    torch.manual_seed(3)
    drop = encoder._dropped_views([v[:8] for v in views])  # the same draws as the forward pass makes
    torch.manual_seed(3)
    b = encoder(changed)
    agentview_dropped = drop.reshape(8, 2, 16)[:, 0, 0]
    assert agentview_dropped.any() and not agentview_dropped.all()
    assert torch.allclose(a[agentview_dropped], b[agentview_dropped], atol=1e-6)
    assert not torch.allclose(a[~agentview_dropped], b[~agentview_dropped])
    # At evaluation every camera is read.
    encoder.eval()
    assert not torch.allclose(encoder(obs), encoder(changed))


def test_the_tcp_frame_embedding_of_a_wrist_camera_ignores_where_the_arm_is():
    from scipy.spatial.transform import Rotation

    model = _two_camera_encoder(tcp_embedding=True, tcp_cameras=("wrist",))
    encoder = model.encoder.eval()
    obs = _observation(2)
    R0 = Rotation.from_euler("xyz", [10, -20, 30], degrees=True).as_matrix()
    obs["proprio"][:, :3] = torch.tensor([0.1, -0.05, 0.2])
    obs["proprio"][:, 3:9] = torch.tensor(np.concatenate([R0[:, 0], R0[:, 1]]), dtype=torch.float32)
    obs["wrist.vertex"] = 0.2 * torch.rand(2, 32, 32, 3) + obs["proprio"][:, None, None, :3]
    # The whole scene (arm and what the wrist sees) moved and turned rigidly in the BEV frame.
    R = torch.tensor(Rotation.from_euler("z", 40, degrees=True).as_matrix(), dtype=torch.float32)
    t = torch.tensor([0.05, 0.1, 0.0])
    moved = dict(obs)
    moved["wrist.vertex"] = obs["wrist.vertex"] @ R.T + t
    p = obs["proprio"][:, :3] @ R.T + t
    rot = R @ rot6d_to_matrix(obs["proprio"][:, 3:9])
    moved["proprio"] = obs["proprio"].clone()
    moved["proprio"][:, :3], moved["proprio"][:, 3:9] = p, torch.cat([rot[..., :, 0], rot[..., :, 1]], dim=-1)
    from dexbev.policies.flow.embeddings import patch_mean

    a, b = (
        encoder._tcp_embedding(o, "wrist", (32, 32), patch_mean(o["wrist.vertex"], encoder.cfg.patch))
        for o in (obs, moved)
    )
    assert torch.allclose(a, b, atol=1e-4)
    assert not torch.allclose(
        encoder.pe.from_vertex(obs["wrist.vertex"], encoder.bounds, 8),
        encoder.pe.from_vertex(moved["wrist.vertex"], encoder.bounds, 8),
        atol=1e-3,
    )


def test_with_the_ground_fill_a_bev_encoder_reads_the_same_whichever_table_cells_went_unseen():
    cfg = dict(encoder="dexbev", bev=True, views=False, chunk_steps=4, width=32, bev_patch=8, channels=(8, 16))
    R, table = 32, torch.tensor([210, 200, 190], dtype=torch.uint8)
    from dexbev.geometry import BevGrid

    xc, yc = BevGrid(extent=1.5, resolution=R).cell_centers()  # the default RoI's cells
    vertex = torch.stack([torch.tensor(xc), torch.tensor(yc), torch.full((R, R), 0.02)], -1)[None].float()
    rgb = table.expand(1, R, R, 3).clone()
    vertex[0, 10:14, 10:14, 2], rgb[0, 10:14, 10:14] = 0.06, torch.tensor([200, 30, 30], dtype=torch.uint8)
    obs = {"proprio": torch.zeros(1, 20), "task_id": torch.zeros(1, dtype=torch.int32)}
    seen_a = {**obs, "bev_rgb": rgb.clone(), "bev_vertex": vertex.clone()}
    seen_b = {**obs, "bev_rgb": rgb.clone(), "bev_vertex": vertex.clone()}
    seen_a["bev_rgb"][0, 20:, :8], seen_a["bev_vertex"][0, 20:, :8] = 0, float("nan")  # one camera's shadow
    seen_b["bev_rgb"][0, :6, 24:], seen_b["bev_vertex"][0, :6, 24:] = 0, float("nan")  # another's frustum edge
    torch.manual_seed(0)
    filled = FlowPolicy(PolicyConfig(**cfg, bev_fill="ground")).encoder.eval()
    torch.manual_seed(0)
    plain = FlowPolicy(PolicyConfig(**cfg)).encoder.eval()
    with torch.no_grad():
        assert torch.allclose(filled(seen_a), filled(seen_b), atol=1e-6)
        assert not torch.allclose(plain(seen_a), plain(seen_b), atol=1e-3)
    with pytest.raises(ValueError, match="bev_fill"):
        PolicyConfig(**cfg, bev_fill="inpaint")
    with pytest.raises(ValueError, match="draw_robot"):
        PolicyConfig(**cfg, draw_robot="beside")
    assert PolicyConfig(**cfg, draw_robot=True).draw_robot == "over"  # checkpoints before `under` stored a bool
    assert "bev_robot" in FlowPolicy(PolicyConfig(**cfg, draw_robot="under")).inputs  # drawn without its channels


def test_the_tcp_frame_embedding_of_the_bev_says_where_each_cell_is_from_the_gripper():
    from scipy.spatial.transform import Rotation

    cfg = dict(encoder="dexbev", bev=True, views=False, chunk_steps=4, width=32, bev_patch=8, channels=(8, 16))
    encoder = FlowPolicy(PolicyConfig(**cfg, bev_tcp_embedding=True)).encoder.eval()
    obs = _observation(2)
    R0 = Rotation.from_euler("xyz", [180, 0, 25], degrees=True)  # a gripper pointing down, turned about z
    p0 = torch.tensor([0.1, -0.05, 0.2])
    obs["proprio"][:, :3] = p0
    obs["proprio"][:, 3:9] = torch.tensor(np.concatenate([R0.as_matrix()[:, 0], R0.as_matrix()[:, 1]]))
    # The patch means in the TCP frame, against scipy's R0^-1 (v - p0) of every pixel, then averaged.
    from dexbev.policies.flow.embeddings import patch_mean, rigid_transform_patches

    v = obs["bev_vertex"].numpy()
    pixels_tcp = R0.inv().apply((v - p0.numpy()).reshape(-1, 3)).reshape(v.shape)
    expected, expected_frac = patch_mean(torch.from_numpy(pixels_tcp), 8)
    mean, frac = patch_mean(obs["bev_vertex"], 8)
    assert torch.equal(frac, expected_frac)
    seen = (frac > 0).expand_as(mean)
    moved_means = rigid_transform_patches(mean, encoder._T_tcp_bev(obs))
    assert np.allclose(moved_means[seen].numpy(), expected[seen].numpy(), atol=1e-5)
    # Scene and gripper moved together: the TCP-frame embedding stays, the BEV-frame one does not.
    R = torch.tensor(Rotation.from_euler("z", 30, degrees=True).as_matrix(), dtype=torch.float32)
    t = torch.tensor([0.08, -0.1, 0.0])
    moved = dict(obs, bev_vertex=obs["bev_vertex"] @ R.T + t, proprio=obs["proprio"].clone())
    rot = R @ rot6d_to_matrix(obs["proprio"][:, 3:9])
    moved["proprio"][:, :3] = p0 @ R.T + t
    moved["proprio"][:, 3:9] = torch.cat([rot[..., :, 0], rot[..., :, 1]], dim=-1)

    def tcp_embedding(o):
        mean, frac = patch_mean(o["bev_vertex"], 8)
        return encoder.pe_bev_tcp.from_patches(
            rigid_transform_patches(mean, encoder._T_tcp_bev(o)), frac, encoder.tcp_bounds
        )

    assert torch.allclose(tcp_embedding(obs), tcp_embedding(moved), atol=1e-4)
    assert not torch.allclose(
        encoder.pe.from_vertex(obs["bev_vertex"], encoder.bounds, 8),
        encoder.pe.from_vertex(moved["bev_vertex"], encoder.bounds, 8),
        atol=1e-3,
    )
    # The BEV tokens now depend on where the gripper is; without the knob only the proprio token does.
    gripper_moved = dict(obs, proprio=obs["proprio"].clone())
    gripper_moved["proprio"][:, 0] += 0.1
    plain = FlowPolicy(PolicyConfig(**cfg)).encoder.eval()
    assert encoder.pe_bev_tcp is not None and plain.pe_bev_tcp is None
    with torch.no_grad():
        assert not torch.allclose(tcp_embedding(obs), tcp_embedding(gripper_moved), atol=1e-4)
    for knob in ("tcp_embedding", "bev_tcp_embedding"):
        with pytest.raises(ValueError, match=f"{knob} needs frame: bev"):
            PolicyConfig(**cfg, frame="base", **{knob: True})
