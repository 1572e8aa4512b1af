"""The policy's parts against closed forms, and the privileged-state policy end to end on the session's sim cache."""

import warnings

import numpy as np
import pytest
import torch

from dexbev.policies.flow import FlowPolicy, PolicyConfig


def _batch(n=8, R=32, M=4, objects=0):
    g = torch.Generator().manual_seed(0)
    batch = {
        "bev_rgb": torch.randint(0, 255, (n, R, R, 3), dtype=torch.uint8, generator=g),
        "bev_height": torch.rand(n, R, R, generator=g),
        "proprio": torch.rand(n, 20, generator=g),
        "actions": torch.rand(n, M, 20, generator=g),
        "task_id": torch.zeros(n, dtype=torch.int32),
        "arm_mask": torch.tensor([[True, False]] * n),
    }
    if objects:
        batch["object_state"] = torch.rand(n, 9 * objects, generator=g)
    return batch


def test_the_empty_arm_slot_carries_no_loss():
    torch.manual_seed(0)
    model = FlowPolicy(PolicyConfig(chunk_steps=4, channels=(8, 16), width=32))
    batch = _batch()
    torch.manual_seed(1)
    a = model.loss(batch)
    batch["actions"][..., 10:] += 100.0  # garbage in the second (empty) arm slot
    torch.manual_seed(1)
    assert model.loss(batch).item() == pytest.approx(a.item(), rel=1e-6)


def test_flow_times_favour_the_noisy_end_as_the_beta_law_says():
    cfg = PolicyConfig(time_beta=(1.5, 1.0), time_max=0.999)
    sigma = FlowPolicy(cfg).expert.sample_times(200_000, "cpu")
    assert float(sigma.mean()) == pytest.approx(0.999 * (1 - 1.5 / 2.5), abs=3e-3)  # E[Beta(a, b)] = a / (a + b)
    assert float((sigma < 0.5).float().mean()) == pytest.approx(1 - 0.5**1.5, abs=3e-3)  # P(B > 0.5) for Beta(1.5, 1)


def test_sampling_starts_from_noise_scaled_by_noise_scale():
    cfg = PolicyConfig(chunk_steps=4, channels=(8, 16), width=32, flow_steps=10)
    expert = FlowPolicy(cfg).expert
    for p in expert.net.parameters():  # a zero velocity field: the sample is the starting noise itself
        torch.nn.init.zeros_(p)
    c = torch.zeros(2, cfg.width)
    noise = torch.randn(2, 4 * cfg.state_dim, generator=torch.Generator().manual_seed(3))
    for scale in (1.0, 0.5, 0.0):
        got = expert.sample(c, torch.Generator().manual_seed(3), noise_scale=scale)
        torch.testing.assert_close(got, scale * noise)


def test_the_state_encoder_needs_object_state():
    with pytest.raises(ValueError, match="needs the privileged object state"):
        PolicyConfig(encoder="state")
    model = FlowPolicy(PolicyConfig(encoder="state", object_dim=9, chunk_steps=4, width=32))
    chunk = model.sample(_batch(objects=1))
    assert chunk.shape == (8, 4, 20) and torch.isfinite(chunk).all()


def test_a_state_policy_trains_on_the_sim_cache_and_acts_from_the_simulator(sim_storage, tmp_path):
    from dexbev.config import load_experiment_config
    from dexbev.diagnostics.chunk_fit import fit_by_phase
    from dexbev.policies.flow.checkpoint import load_policy
    from dexbev.policies.flow.observation import PolicyChunks
    from dexbev.policies.flow.training import train
    from dexbev.policies.frames import bev_frame
    from dexbev.sim.benchmark import BenchmarkEnv

    storage, out = sim_storage
    assert "object_state" in out["cache"]["fields"] and out["cache"]["objects"] == ["cube"]
    exp = load_experiment_config("ladder_state", ["train.steps=30", "train.batch_size=16", "train.warmup_steps=3"])
    result = train(exp, [storage / "cache" / "sim_lift_panda"], tmp_path, progress=False)
    model, state = load_policy(result["checkpoint"])
    assert state["weights"] == "ema" and state["objects"] == ["cube"] and np.isfinite(result["final_loss"])
    # the chunk-fit diagnostic on the same checkpoint: all samples, then the distance bins
    rows = fit_by_phase(result["checkpoint"], storage / "cache" / "sim_lift_panda", samples=24, batch_size=8)
    assert rows[0]["tcp_to_object"] == "all" and rows[0]["samples"] == 24 == sum(r["samples"] for r in rows[1:])
    np.testing.assert_allclose(
        rows[0]["position_m"], sum(r["position_m"] * r["samples"] for r in rows[1:] if r["samples"]) / 24
    )
    bev = dict(out["aligned"].info.bev)
    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "official", render=False)
        chunks = PolicyChunks(model, state["tasks"], state["grid"], env.robot, state["objects"])
        assert not chunks.needs_images
        T_world_bev = bev_frame(bev)(obs)
        x = chunks.observation(obs, T_world_bev)
        cube_bev = np.linalg.inv(T_world_bev) @ obs["object_poses"]["cube"]
        np.testing.assert_allclose(x["object_state"][0, :3].numpy(), cube_bev[:3, 3], atol=1e-6)
        assert chunks(obs, T_world_bev).shape == (out["cache"]["chunk"]["steps"], 20)
        # eval.noise_scale = 0: the chunk no longer depends on the episode's sampling seed; at 1 it does
        still = PolicyChunks(model, state["tasks"], state["grid"], env.robot, state["objects"], noise_scale=0.0)
        drawn = []
        for controller in (still, chunks):
            for seed in (1, 2):
                controller.reset(seed)
                drawn.append(controller(obs, T_world_bev))
        np.testing.assert_array_equal(drawn[0], drawn[1])
        assert np.abs(drawn[2] - drawn[3]).max() > 1e-4


def test_ray_points_are_the_vertex_spectrum():
    from dexbev.geometry import lid_depths, look_at, vertex_spectrum
    from dexbev.policies.flow.embeddings import ray_points

    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    T = look_at([0.8, -0.4, 0.9], [0.0, 0.0, 0.0])
    ref = vertex_spectrum(K, T, 48, 64, 0.2, 2.5, 8)  # numba kernel, (H, W, M, 3)
    pixels = torch.tensor([[7.5, 7.5], [39.5, 23.5], [0.0, 47.0]])
    got = ray_points(
        torch.tensor(K)[None].float(),
        torch.tensor(T)[None].float(),
        pixels,
        torch.from_numpy(lid_depths(0.2, 2.5, 8)).float(),
    )
    for k, (u, v) in enumerate([(7.5, 7.5), (39.5, 23.5), (0, 47)]):
        if float(u).is_integer():
            np.testing.assert_allclose(got[0, k].numpy(), ref[int(v), int(u)], atol=1e-4)
        else:  # between pixel centres the spectrum is the mean of its four neighbours (it is affine in u, v)
            block = ref[int(v - 0.5) : int(v + 1.5), int(u - 0.5) : int(u + 1.5)].mean(axis=(0, 1))
            np.testing.assert_allclose(got[0, k].numpy(), block, atol=1e-4)


def test_the_vertex_embedding_input_is_the_patch_mean_of_valid_vertices():
    from dexbev.policies.flow.embeddings import patch_mean

    rng = np.random.default_rng(0)
    v = rng.normal(size=(1, 8, 8, 3)).astype(np.float32)  # (B, H, W, 3), NaN where empty
    v[0, :3, :2] = np.nan
    mean, frac = patch_mean(torch.from_numpy(v), 4)
    expected = np.nanmean(v[0].transpose(2, 0, 1).reshape(3, 2, 4, 2, 4), axis=(2, 4))
    np.testing.assert_allclose(mean[0].numpy(), expected, atol=1e-6)
    assert float(frac[0, 0, 0, 0]) == pytest.approx(1 - 6 / 16)


def test_the_patch_mean_is_the_same_in_bands_as_in_one_go(monkeypatch):
    from dexbev.policies.flow import embeddings

    rng = np.random.default_rng(1)
    v = rng.normal(size=(3, 40, 24, 3)).astype(np.float16)  # float16 as the cache stores it; 40 rows: 5 of 8
    v[0, :9, :5] = np.nan
    v[2] = np.nan  # a sample that saw nothing
    v[1, 30, 3] = np.inf  # not a point either
    whole = embeddings.patch_mean(torch.from_numpy(v), 8)
    monkeypatch.setattr(embeddings, "PATCH_BAND_VALUES", 1)  # one band of patch rows at a time
    banded = embeddings.patch_mean(torch.from_numpy(v), 8)
    assert all(torch.equal(a, b) for a, b in zip(whole, banded))
    f = v.astype(np.float64)
    f[~np.isfinite(f).all(-1)] = np.nan
    blocks = f.reshape(3, 5, 8, 3, 8, 3)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the empty patches' nanmean
        expected = np.nanmean(blocks, axis=(2, 4)).transpose(0, 3, 1, 2)
    seen = np.isfinite(expected)
    np.testing.assert_allclose(banded[0].numpy()[seen], expected[seen], rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(banded[1][:, 0].numpy(), np.isfinite(blocks[..., 0]).mean(axis=(2, 4)))


@pytest.mark.parametrize(
    "views, bev, positional, latents, per_branch, backbone",
    [
        (True, True, "3d", 0, False, "cnn"),
        (True, True, "3d", 4, False, "cnn"),
        (True, True, "3d", 4, True, "cnn"),
        (False, True, "3d", 4, True, "cnn"),
        (True, False, "2d", 4, True, "cnn"),
        (True, True, "3d", 4, True, "strided_cnn"),
    ],
)
def test_the_token_encoder_variants(views, bev, positional, latents, per_branch, backbone):
    cfg = PolicyConfig(
        encoder="dexbev",
        views=views,
        bev=bev,
        positional=positional,
        cameras=("front", "wrist"),
        fusion_per_branch=per_branch,
        depth_cameras=("front",),
        view_size=(32, 32),
        patch=8,
        bev_patch=8,
        channels=(8, 16),
        width=32,
        backbone=backbone,
        heads=2,
        layers=1,
        chunk_steps=4,
        tasks=("lift the red cube", "stack the cubes"),
        fusion_latents=latents,
    )
    model = FlowPolicy(cfg)
    n = 3
    batch = _batch(n, R=32)
    batch["task_id"] = torch.tensor([0, 1, 0])
    batch["bev_vertex"] = torch.rand(n, 32, 32, 3)
    batch["front.rgb"] = torch.randint(0, 255, (n, 32, 32, 3), dtype=torch.uint8)
    batch["front.vertex"] = torch.rand(n, 32, 32, 3)
    batch["wrist.rgb"] = torch.randint(0, 255, (n, 32, 32, 3), dtype=torch.uint8)
    batch["wrist.K"] = torch.tensor([[40.0, 0, 15.5], [0, 40.0, 15.5], [0, 0, 1]]).expand(n, 3, 3)
    batch["wrist.T_bev_cam"] = torch.eye(4).expand(n, 4, 4).clone()
    loss = model.loss(batch)
    loss.backward()
    assert torch.isfinite(loss)
    used = set(model.inputs)
    assert ("bev_vertex" in used) == bev and ("front.rgb" in used) == views
    assert ("wrist.K" in used) == (views and positional == "3d")
    assert (model.encoder.view_pe_2d is not None) == (views and positional == "2d")
    assert (model.encoder.fusion.cross_rest is not None) == (views and bev and latents > 0 and per_branch)
    assert model.sample(batch).shape == (n, 4, 20)


def test_the_patch_stem_is_the_strided_convolution():
    from dexbev.policies.flow.layers import PatchStem

    stem = PatchStem(3, 8, 4)
    x = torch.randn(2, 3, 16, 12)
    expected = torch.nn.functional.conv2d(x, stem.weight, stem.bias, stride=4)
    torch.testing.assert_close(stem(x), expected, atol=1e-5, rtol=1e-5)


def test_the_strided_backbone_gives_one_token_per_patch_with_a_wider_receptive_field():
    """A stem of patch / 2^(n-1) pixels, then n-1 stride-2 3×3 convs: a patch-strided token grid whose tokens
    see a closed-form window wider than their patch (with the norms, which mix all positions, left out)."""
    from dexbev.policies.flow.layers import image_backbone

    torch.manual_seed(0)
    net = image_backbone((8, 16, 16), 8, strided=True)
    x = torch.randn(1, 3, 32, 32, requires_grad=True)
    assert net(x).shape == (1, 16, 4, 4)
    assert (
        net[0].kernel_size == (2, 2) and [m.stride for m in net if isinstance(m, torch.nn.Conv2d)][1:] == [(2, 2)] * 2
    )
    local = torch.nn.Sequential(*[torch.nn.Identity() if isinstance(m, torch.nn.GroupNorm) else m for m in net])
    (grad,) = torch.autograd.grad(local(x)[0, :, 1, 1].sum(), x)
    # token m of a stem-2 + two stride-2 3x3 (padding 1) stages reads pixels 8m-6 .. 8m+7 on each axis
    expected = torch.zeros(32, 32, dtype=torch.bool)
    expected[2:16, 2:16] = True
    assert torch.equal(grad[0].abs().sum(0) > 0, expected)
    with pytest.raises(ValueError, match="patch 12 is not a multiple of 8"):
        image_backbone((8, 16, 16, 32), 12, strided=True)


@pytest.mark.parametrize("latents, groups", [(0, 1), (3, 1), (3, 2)])
def test_the_fusion_reads_image_tokens_as_a_set(latents, groups):
    """Image tokens carry their position only in their (3D) embedding: the fused readout does not depend on
    their order within a group, and does depend on every group's content, with full self-attention, with
    latent cross-attention, and with one cross-attention per group (views, BEV)."""
    from dexbev.policies.flow.layers import Fusion

    torch.manual_seed(0)
    fusion = Fusion(16, 2, 2, latents, groups=groups).eval()
    queries = torch.randn(2, 3, 16)
    images = [torch.randn(2, 10, 16), torch.randn(2, 6, 16)][:groups]
    out = fusion(queries, images)
    shuffled = [g[:, torch.randperm(g.shape[1])] for g in images]
    torch.testing.assert_close(fusion(queries, shuffled), out, atol=1e-5, rtol=1e-5)
    for i in range(groups):
        changed = [g + torch.randn_like(g) if j == i else g for j, g in enumerate(images)]
        assert (fusion(queries, changed) - out).abs().max() > 1e-3
    assert out.shape == (2, 16)
    if groups > 1:
        with pytest.raises(ValueError, match="2 cross-attentions, got 1"):
            fusion(queries, images[:1])


def test_change_frame_is_the_pose_composition():
    from scipy.spatial.transform import Rotation

    from dexbev.geometry import make_transform, matrix_to_quat
    from dexbev.layout import pack_state
    from dexbev.policies.flow.transforms import change_frame

    rng = np.random.default_rng(3)
    T_bev_tcp = np.stack(
        [make_transform(Rotation.random(random_state=i).as_matrix(), rng.normal(size=3)) for i in range(5)]
    )
    T_base_bev = make_transform(Rotation.from_euler("xyz", [0.1, -0.2, 1.0]).as_matrix(), [0.3, -0.1, 0.05])
    state, _ = pack_state(T_bev_tcp[:, None, :3, 3], matrix_to_quat(T_bev_tcp[:, None, :3, :3]), np.full((5, 1), 0.7))
    T_base_tcp = T_base_bev @ T_bev_tcp
    expected, _ = pack_state(
        T_base_tcp[:, None, :3, 3], matrix_to_quat(T_base_tcp[:, None, :3, :3]), np.full((5, 1), 0.7)
    )
    got = change_frame(torch.tensor(state)[None].float(), torch.tensor(T_base_bev)[None].float())[0].numpy()
    np.testing.assert_allclose(got[:, :10], expected[:, :10], atol=1e-5)


def test_a_base_frame_policy_moves_with_its_robot():
    """The 2D ablation's convention: move the robot (base and TCP) rigidly on the table, and its chunk in the
    BEV frame moves the same way (its images are the same: it has no 3D input to notice)."""
    from scipy.spatial.transform import Rotation

    from dexbev.geometry import make_transform
    from dexbev.policies.flow.transforms import change_frame

    cfg = PolicyConfig(
        encoder="dexbev",
        views=True,
        bev=False,
        positional="2d",
        frame="base",
        cameras=("front",),
        view_size=(32, 32),
        patch=8,
        channels=(8, 16),
        width=32,
        heads=2,
        layers=1,
        chunk_steps=4,
        tasks=("lift the red cube",),
    )
    model = FlowPolicy(cfg).eval()
    obs = {
        "front.rgb": torch.randint(0, 255, (1, 32, 32, 3), dtype=torch.uint8),
        "task_id": torch.tensor([0]),
        "proprio": torch.tensor([[0.4, 0.1, 0.3, 1, 0, 0, 0, 1, 0, 0.2] + [0.0] * 10]),
        "T_bev_base": torch.eye(4)[None],
    }
    G = torch.tensor(make_transform(Rotation.from_euler("z", 30, degrees=True).as_matrix(), [0.1, -0.05, 0.0]))[
        None
    ].float()
    moved = dict(obs, proprio=change_frame(obs["proprio"], G), T_bev_base=G @ obs["T_bev_base"])
    a = model.sample(obs, generator=torch.Generator().manual_seed(5))
    b = model.sample(moved, generator=torch.Generator().manual_seed(5))
    np.testing.assert_allclose(b[0, :, :10].numpy(), change_frame(a, G)[0, :, :10].numpy(), atol=1e-4)


@pytest.mark.parametrize("experiment", ["result_dexbev", "result_dexbev_bev", "result_ablation_2d"])
def test_the_result_models_train_save_load_and_act_in_the_simulator(experiment, sim_storage, tmp_path):
    from dexbev.config import load_experiment_config
    from dexbev.policies.flow.checkpoint import load_policy
    from dexbev.policies.flow.observation import PolicyChunks
    from dexbev.policies.flow.training import train
    from dexbev.policies.frames import bev_frame
    from dexbev.sim.benchmark import BenchmarkEnv

    storage, out = sim_storage
    exp = load_experiment_config(experiment, ["train.steps=3", "train.batch_size=4", "train.warmup_steps=1"])
    result = train(exp, [storage / "cache" / "sim_lift_panda"], tmp_path, progress=False)
    model, state = load_policy(result["checkpoint"])
    assert state["weights"] == "ema" and state["steps"] == 3 and state["grid"] == out["cache"]["grid"]
    assert (model.cfg.frame == "base") == (experiment == "result_ablation_2d")
    assert ("bev_rgb" in model.inputs) == (experiment != "result_ablation_2d")
    bev = dict(out["aligned"].info.bev)
    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "camera+layout")
        chunks = PolicyChunks(model, state["tasks"], state["grid"], env.robot, state["objects"])
        assert chunks.needs_images
        chunk = chunks(obs, bev_frame(bev)(obs))
    assert chunk.shape == (out["cache"]["chunk"]["steps"], 20) and np.isfinite(chunk).all()


def test_model_cameras_picks_the_views_that_become_tokens(sim_storage, tmp_path):
    from dexbev.config import load_experiment_config
    from dexbev.policies.flow.checkpoint import load_policy
    from dexbev.policies.flow.observation import PolicyChunks
    from dexbev.policies.flow.training import train
    from dexbev.policies.frames import bev_frame
    from dexbev.sim.benchmark import BenchmarkEnv

    storage, out = sim_storage
    cache = storage / "cache" / "sim_lift_panda"
    assert set(out["cache"]["cameras"]) == {"agentview", "robot0_eye_in_hand"}
    exp = load_experiment_config(
        "probe_ablation_no_wrist", ["train.steps=2", "train.batch_size=4", "train.warmup_steps=1"]
    )
    model, state = load_policy(train(exp, [cache], tmp_path, progress=False)["checkpoint"])
    assert model.cfg.cameras == ("agentview",)
    assert {k.split(".")[0] for k in model.inputs if "." in k} == {"agentview"}
    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "camera")
        x = PolicyChunks(model, state["tasks"], state["grid"], env.robot, state["objects"]).observation(
            obs, bev_frame(dict(out["aligned"].info.bev))(obs)
        )
    assert not any(k.startswith("robot0_eye_in_hand") for k in x)
    bad = load_experiment_config("probe_ablation_no_wrist", ["train.steps=2", "model.cameras=[frontview]"])
    with pytest.raises(ValueError, match=r"probe_ablation_no_wrist.*\['frontview'\].*sim_lift_panda"):
        train(bad, [cache], tmp_path / "bad", progress=False)


def test_a_state_policy_on_two_tasks_reads_each_object_in_its_own_slot(sim_storage, tmp_path):
    """The privileged-state reference on the suite: Lift has a cube, Stack cubeA and cubeB. The object state has one
    slot per name (zeros where a task has none) in training and in the live observation alike."""
    from dexbev.config import load_experiment_config
    from dexbev.data.loader import BevCacheDataset
    from dexbev.pipeline import run
    from dexbev.policies.flow.checkpoint import load_policy
    from dexbev.policies.flow.observation import PolicyChunks
    from dexbev.policies.flow.training import train
    from dexbev.policies.frames import bev_frame
    from dexbev.sim.benchmark import BenchmarkEnv

    storage, _ = sim_storage
    exp = load_experiment_config("ladder_state", ["train.steps=4", "train.batch_size=8", "train.warmup_steps=1"])
    table = run("sim_stack_panda_100", tmp_path / "table", ["source.n_episodes=1"], progress=False)
    with pytest.raises(ValueError, match=r"'ladder_state': the datasets are in different BEV frames"):
        train(
            exp,
            [storage / "cache" / "sim_lift_panda", tmp_path / "table" / "cache" / table["cache"]["name"]],
            tmp_path / "mixed",
            progress=False,
        )
    world = ["source.n_episodes=1", "bev.frame=roi_bottom_center", "bev.table_camera=null"]  # sim_lift_panda's frame
    stack = run("sim_stack_panda_100", tmp_path / "store", world, progress=False)
    caches = [storage / "cache" / "sim_lift_panda", tmp_path / "store" / "cache" / "sim_stack_panda_100"]
    ds = BevCacheDataset(caches, fields=["object_state", "task_id"])
    assert ds.objects == ["cube", "cubeA", "cubeB"]
    lift, last = ds[0]["object_state"], ds[len(ds) - 1]["object_state"]
    assert lift.shape == last.shape == (27,) and lift[:9].any() and not lift[9:].any()
    assert not last[:9].any() and last[9:18].any() and last[18:].any()
    model, state = load_policy(train(exp, caches, tmp_path / "train", progress=False)["checkpoint"])
    assert state["objects"] == ["cube", "cubeA", "cubeB"] and model.cfg.object_dim == 27
    # One of its tasks' caches alone, read in the policy's slots (the diagnostics do): the same sample as in training.
    alone = BevCacheDataset(caches[1:], fields=["object_state", "task_id"], objects=state["objects"])
    assert torch.equal(alone[len(alone) - 1]["object_state"], last)
    with pytest.raises(ValueError, match=r"the cache's objects \['cubeA', 'cubeB'\] have no slot among \['cube'\]"):
        BevCacheDataset(caches[1:], fields=["object_state"], objects=["cube"])
    from dexbev.diagnostics.chunk_fit import fit_by_phase

    rows = {r["tcp_to_object"]: r for r in fit_by_phase(tmp_path / "train" / "checkpoint.pt", caches[1], samples=16)}
    carried = [r["samples"] for label, r in rows.items() if label.startswith("carried")]
    assert rows["all"]["samples"] == 16 and sum(carried) == rows["0–3 cm"]["samples"]
    with BenchmarkEnv("stack", "panda") as env:
        obs = env.reset(1000, "official", render=False)
        chunks = PolicyChunks(model, state["tasks"], state["grid"], env.robot, state["objects"])
        T_world_bev = bev_frame(dict(stack["aligned"].info.bev))(obs)
        x = chunks.observation(obs, T_world_bev)["object_state"][0]
        cube_b = np.linalg.inv(T_world_bev) @ obs["object_poses"]["cubeB"]
        assert not x[:9].any()
        np.testing.assert_allclose(x[18:21].numpy(), cube_b[:3, 3], atol=1e-6)
        assert chunks(obs, T_world_bev).shape[1] == 20
