"""raw -> aligned -> cache on a generated sim dataset, checked against independent facts."""

import json

import duckdb
import mujoco
import numpy as np
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest
import torch
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from dexbev.data.cache import build_shard, load_cache_index
from dexbev.data.cache_build import build_cache
from dexbev.data.loader import BevCacheDataset, make_dataloader, prefetched
from dexbev.data.robot_layer import robot_mask
from dexbev.geometry import BevGrid, aligned_vertex_map, invert_transform
from dexbev.geometry.mesh import mesh_bev, mesh_depth
from dexbev.geometry.reference import render_bev_reference
from dexbev.layout import pack_state
from dexbev.paths import DatasetPaths
from dexbev.robots import load_robot
from tests.conftest import SIM_OVERRIDES


def test_raw_store_matches_lerobots_own_parquet(sim_storage):
    storage, out = sim_storage
    raw = out["raw"]
    assert raw.info.stage == "raw" and len(raw) == 2
    # The source parquet as lerobot wrote it, read by pyarrow alone.
    source = pads.dataset(str(storage / "work" / "sources" / "dexbev" / "sim_lift_panda" / "data")).to_table()
    state = np.stack(source.column("observation.state").to_numpy(zero_copy_only=False))
    ours = np.concatenate([ep.joint_positions for ep in raw])
    np.testing.assert_allclose(ours, state, atol=1e-6)
    assert raw.info.n_frames == source.num_rows


def test_stores_are_readable_by_duckdb_and_pyarrow(sim_storage):
    _, out = sim_storage
    for store in (out["raw"], out["aligned"]):
        n = duckdb.sql(f"SELECT count(*) FROM '{store.parquet_glob}'").fetchall()[0][0]
        assert n == store.info.n_frames
        table = pq.read_table(store.episode_files[0])
        assert table.num_rows == store.info.episodes[0]["frames"]
    tau_ok = duckdb.sql(
        f"SELECT bool_and(d > 0) FROM (SELECT tau - lag(tau) OVER (PARTITION BY episode_index ORDER BY frame_index) "
        f"AS d "
        f"FROM '{out['aligned'].parquet_glob}') WHERE d IS NOT NULL"
    ).fetchall()[0][0]
    assert tau_ok


def _independent_fk(robot, q):
    """T_base_tcp straight from MuJoCo's kinematics on the robot model (no dexbev FK code)."""
    model = robot.model
    data = mujoco.MjData(model)
    arm = robot.arms["right"]
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in arm.joints]
    data.qpos[adr] = q
    mujoco.mj_kinematics(model, data)
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.base_body)
    s = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, arm.tcp_site)
    T_w_b = np.eye(4)
    T_w_b[:3, :3], T_w_b[:3, 3] = data.xmat[b].reshape(3, 3), data.xpos[b]
    T_w_s = np.eye(4)
    T_w_s[:3, :3], T_w_s[:3, 3] = data.site_xmat[s].reshape(3, 3), data.site_xpos[s]
    return np.linalg.inv(T_w_b) @ T_w_s


def test_every_aligned_tcp_equals_T_bev_world_times_fk(sim_storage):
    _, out = sim_storage
    raw, aligned = out["raw"], out["aligned"]
    robot = load_robot("panda")
    for i in range(len(aligned)):
        r, a = raw.read(i), aligned.read(i)
        T_bev_world = invert_transform(np.array(a.meta["T_world_bev"]))
        for t in range(0, r.n_frames, 7):
            expected = T_bev_world @ r.T_ref_base[t] @ _independent_fk(robot, r.joint_positions[t])
            np.testing.assert_allclose(a.tcp_pose[t, 0, :3], expected[:3, 3], atol=1e-6)
            R = Rotation.from_quat(a.tcp_pose[t, 0, 3:]).as_matrix()
            np.testing.assert_allclose(R, expected[:3, :3], atol=1e-6)
        # The dataset's own EE field lags the joints by one physics substep; FK is what we use.
        assert a.meta["tcp_offset"]["position_max_m"] < 2e-3


def test_cameras_and_base_are_reexpressed_in_the_bev_frame(sim_storage, sim_cfg):
    _, out = sim_storage
    raw, aligned = out["raw"], out["aligned"]
    roi = sim_cfg.bev.roi
    for i in range(len(aligned)):
        r, a = raw.read(i), aligned.read(i)
        T_world_bev = np.array(a.meta["T_world_bev"])
        # roi_bottom_center: the origin is the centre of the RoI's bottom face, axes along the world's.
        np.testing.assert_allclose(T_world_bev[:3, 3], [roi.center[0], roi.center[1], roi.center[2] - roi.size[2] / 2])
        np.testing.assert_allclose(T_world_bev[:3, :3], np.eye(3))
        for cam in r.cameras:
            np.testing.assert_allclose(
                a.cameras[cam].T_ref_cam, invert_transform(T_world_bev) @ r.cameras[cam].T_ref_cam, atol=1e-9
            )
        np.testing.assert_allclose(a.T_ref_base, invert_transform(T_world_bev) @ r.T_ref_base, atol=1e-9)


def test_temporal_alignment_evens_out_chunk_lengths(sim_storage):
    _, out = sim_storage
    aligned = out["aligned"]
    summary = aligned.info.provenance["temporal"]
    assert summary["chunk_cv_after"] < summary["chunk_cv_before"]
    for e in aligned.info.episodes:
        m = e["meta"]["temporal"]
        assert m["frames_dropped"] == 0  # static: keep
        assert m["duration_before_s"] > 0 and m["duration_after_s"] > 0


def test_cache_samples_against_independent_references(sim_storage, sim_cfg):
    storage, out = sim_storage
    aligned, index = out["aligned"], out["cache"]
    assert index["samples"] == aligned.info.n_frames
    paths = DatasetPaths(storage, "sim_lift_panda")
    ds = BevCacheDataset(paths.cache, views=True, bev_vertex=True)
    assert len(ds) == aligned.info.n_frames
    ep = aligned.read(1)
    offset = aligned.info.episodes[0]["frames"]
    grid = BevGrid(sim_cfg.bev.extent, sim_cfg.bev.resolution, sim_cfg.bev.z_min, sim_cfg.bev.z_max)
    M, spacing = sim_cfg.cache.chunk_steps, sim_cfg.cache.chunk_spacing_s
    robot = load_robot("panda")
    spline = CubicSpline(ep.tau, ep.tcp_pose[:, 0, :3], axis=0)
    for f in (0, 10, ep.n_frames - 1):
        s = ds[offset + f]
        assert int(s["task_id"]) == ds.tasks.index(ep.tasks[f])
        state, mask = pack_state(ep.tcp_pose[f : f + 1, :, :3], ep.tcp_pose[f : f + 1, :, 3:], ep.gripper[f : f + 1])
        np.testing.assert_allclose(s["proprio"].numpy(), state[0], atol=1e-6)
        assert s["arm_mask"].tolist() == [True, False]
        assert not s["actions"][:, 10:].any()  # slot 1 empty for a single arm
        t = np.clip(ep.tau[f] + spacing * np.arange(1, M + 1), ep.tau[0], ep.tau[-1])
        np.testing.assert_allclose(s["actions"][:, :3].numpy(), spline(t), atol=1e-5)
        # The BEV image against the plain numpy (lexsort) rasteriser over the same points: every camera's, less
        # the robot's own pixels (their mask is checked against MuJoCo's segmentation in test_robot_layer.py).
        vertices, faces = robot.surface(ep.joint_positions[f], ep.gripper[f])
        pts, cols = [], []
        for c in ep.cameras.values():
            T_cam_base = invert_transform(c.T_ref_cam[f]) @ ep.T_ref_base[f]
            mask = robot_mask(c.depth[f], mesh_depth(vertices, faces, c.K[f], T_cam_base, c.depth[f].shape))
            pts.append(aligned_vertex_map(c.depth[f], c.K[f], c.T_ref_cam[f])[~mask])
            cols.append(c.rgb[f][~mask])
        ref = render_bev_reference(np.concatenate(pts), np.concatenate(cols), grid)
        # The robot layer: the top and bottom of the robot's model over each cell, in the BEV frame.
        top, bottom = mesh_bev(vertices @ ep.T_ref_base[f][:3, :3].T + ep.T_ref_base[f][:3, 3], faces, grid)
        slab = s["bev_robot"].numpy().astype(np.float32)
        assert np.array_equal(np.isnan(slab[..., 0]), np.isnan(top)) and (~np.isnan(top)).sum() > 100
        np.testing.assert_allclose(slab[..., 0][~np.isnan(top)], top[~np.isnan(top)], atol=2e-3)
        np.testing.assert_allclose(slab[..., 1][~np.isnan(top)], bottom[~np.isnan(top)], atol=2e-3)
        got_h = s["bev_height"].numpy().astype(np.float32)
        assert np.array_equal(np.isnan(got_h), np.isnan(ref.height))
        ok = ~np.isnan(ref.height)
        assert np.abs(got_h[ok] - ref.height[ok]).max() < 2e-3  # float16 storage
        assert (s["bev_rgb"].numpy() != ref.rgb).any(axis=-1).mean() < 0.01
        np.testing.assert_allclose(s["bev_vertex"][..., 2].numpy().astype(np.float32)[ok], got_h[ok])
        # Camera views: the float16 vertex map is the aligned vertex map of the resized depth.
        assert s["agentview.vertex"].shape == (*sim_cfg.cache.view_size, 3)


def test_the_cache_knows_which_camera_rides_on_the_tcp_and_how_much_each_sample_saw(sim_storage):
    _, out = sim_storage
    cameras = out["cache"]["cameras"]
    assert cameras["robot0_eye_in_hand"]["on_tcp"] and not cameras["agentview"]["on_tcp"]
    observed = out["cache"]["observed"]
    assert 0.0 < observed["min"] <= observed["mean"] < 1.0
    assert out["cache"]["grid"]["robot_layer"] is True


def test_loader_recipe_batches(sim_storage):
    storage, _ = sim_storage
    ds = BevCacheDataset(DatasetPaths(storage, "sim_lift_panda").cache)
    batch = next(iter(make_dataloader(ds, batch_size=8, num_workers=0)))
    assert batch["bev_rgb"].shape == (8, 224, 224, 3)
    assert batch["actions"].shape == (8, 16, 20)


def test_prefetched_batches_are_the_loaders_in_order_and_a_reader_error_is_raised(sim_storage):
    import threading

    storage, _ = sim_storage
    ds = BevCacheDataset(DatasetPaths(storage, "sim_lift_panda").cache, fields=["actions", "bev_height"])
    plain = list(make_dataloader(ds, batch_size=8, num_workers=0, seed=3))
    ahead = list(prefetched(make_dataloader(ds, batch_size=8, num_workers=0, seed=3)))
    assert len(ahead) == len(plain) > 2
    for a, b in zip(ahead, plain):
        assert a.keys() == b.keys()
        for k in a:  # bit for bit, NaN (cells no camera saw) included
            torch.testing.assert_close(a[k], b[k], rtol=0, atol=0, equal_nan=True)
    for _ in prefetched(make_dataloader(ds, batch_size=8, num_workers=0), depth=1):
        break  # a consumer that stops early stops the reader, too
    assert not [t for t in threading.enumerate() if t.name == "batch-prefetch"]

    def failing():
        yield plain[0]
        raise OSError("frame 7 of episode 3: short read")

    got = prefetched(failing())
    assert torch.equal(next(got)["actions"], plain[0]["actions"])
    with pytest.raises(OSError, match="short read"):
        next(got)


def test_rerun_of_a_committed_stage_does_nothing(sim_storage, sim_cfg):
    storage, out = sim_storage
    paths = DatasetPaths(storage, "sim_lift_panda")
    before = {p: p.stat().st_mtime_ns for p in paths.aligned.rglob("*")}
    from dexbev.align.stage import align

    again = align(sim_cfg, out["raw"], paths.aligned, progress=False)
    assert again.info.config_hash == out["aligned"].info.config_hash
    assert {p: p.stat().st_mtime_ns for p in paths.aligned.rglob("*")} == before


def test_cache_build_resumes_after_a_crash(sim_storage, sim_cfg, tmp_path):
    _, out = sim_storage
    aligned = out["aligned"]
    target = tmp_path / "cache"
    # A crashed build: one shard finished in the partial folder, no index.
    from dexbev.data.cache import cache_spec
    from dexbev.data.stages import cache_hash

    key = cache_hash(sim_cfg, aligned.info.config_hash)
    partial = tmp_path / f".cache.partial-{key}" / "shards"
    partial.mkdir(parents=True)
    spec = cache_spec(sim_cfg, aligned)
    meta = build_shard(spec, 0, str(partial))
    done = partial / "episode_000000" / "bev_rgb.rows"
    stamp = done.stat().st_mtime_ns
    index = build_cache(sim_cfg, aligned, target, workers=1, progress=False)
    assert index["samples"] == aligned.info.n_frames
    assert (target / meta["dir"] / "bev_rgb.rows").stat().st_mtime_ns == stamp  # resumed, not rebuilt
    assert load_cache_index(target)["shards"][0]["samples"] == meta["samples"]
    assert not partial.exists()


def test_stage_hashes_follow_what_each_stage_reads(sim_cfg):
    from omegaconf import OmegaConf

    from dexbev.data.stages import aligned_hash, raw_hash

    edited = OmegaConf.merge(sim_cfg, {"temporal": {"v_std": 0.2}})
    assert raw_hash(edited) == raw_hash(sim_cfg)
    assert aligned_hash(edited, "r") != aligned_hash(sim_cfg, "r")
    other_robot = OmegaConf.merge(sim_cfg, {"robot": {"arms": {"right": {"tcp": {"offset": [0.0, 0.0, 0.01]}}}}})
    assert raw_hash(other_robot) != raw_hash(sim_cfg)
    json.dumps(OmegaConf.to_container(sim_cfg, resolve=True))  # the config is plain data


def test_lerobot_arrow_copies_go_to_a_scratch_cache_that_is_deleted(tmp_path):
    """``datasets.load_dataset`` (what LeRobotDataset opens parquet with) writes its Arrow copy under the scratch
    folder while the block runs, and the folder is gone afterwards; the global cache setting is restored."""
    import datasets
    import pyarrow as pa
    import pyarrow.parquet as pq

    from dexbev.data.sources.hf_scratch import scratch_hf_cache

    pq.write_table(pa.table({"x": list(range(100))}), tmp_path / "part.parquet")
    before = datasets.config.HF_DATASETS_CACHE
    with scratch_hf_cache(tmp_path / "work") as scratch:
        ds = datasets.load_dataset("parquet", data_files=str(tmp_path / "part.parquet"), split="train")
        assert len(ds) == 100 and any(p.suffix == ".arrow" for p in scratch.rglob("*"))
    assert not scratch.exists() and datasets.config.HF_DATASETS_CACHE == before


def test_a_dataset_with_demos_of_reads_that_datasets_stores_and_builds_only_its_cache(sim_storage):
    from dexbev.data.checks import load_dataset_config
    from dexbev.data.stages import dataset_paths, dataset_version
    from dexbev.pipeline import run

    storage, out = sim_storage
    owner = DatasetPaths(storage, "sim_lift_panda")
    before = {p: p.stat().st_mtime_ns for stage in (owner.raw, owner.aligned) for p in stage.rglob("*")}
    head = run("sim_lift_panda_head", storage, SIM_OVERRIDES, stages=("raw", "aligned", "cache"), progress=False)
    assert {p: p.stat().st_mtime_ns for stage in (owner.raw, owner.aligned) for p in stage.rglob("*")} == before
    assert not (storage / "raw" / "sim_lift_panda_head").exists()
    assert not (storage / "aligned" / "sim_lift_panda_head").exists()
    assert not (storage / "work" / "sources" / "dexbev" / "sim_lift_panda_head").exists()
    cfg = load_dataset_config("sim_lift_panda_head", SIM_OVERRIDES)
    paths = dataset_paths(storage, cfg)
    assert (paths.raw, paths.aligned) == (owner.raw, owner.aligned) and paths.cache != owner.cache
    assert head["aligned"].info.config_hash == out["aligned"].info.config_hash
    assert head["cache"]["config_hash"] == dataset_version(cfg) != out["cache"]["config_hash"]
    assert head["cache"]["samples"] == out["cache"]["samples"]
    # The BEV is agentview's alone: the cells only the wrist camera saw are gone, the rest are the same data.
    from dexbev.data.cache_rows import read_field

    both = read_field(owner.cache / out["cache"]["shards"][0]["dir"], "bev_height", "f16_zstd")
    alone = read_field(paths.cache / head["cache"]["shards"][0]["dir"], "bev_height", "f16_zstd")
    assert np.isfinite(alone).sum() < np.isfinite(both).sum()
    assert not any(paths.cache.rglob("agentview.*"))  # cache.views: false


def test_demos_of_refuses_settings_the_shared_stores_do_not_have(tmp_path):
    import shutil

    import pytest

    from dexbev.config import conf_dir
    from dexbev.data.checks import ConfigError, load_dataset_config

    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    head = conf / "dataset" / "sim_lift_panda_head.yaml"
    head.write_text(head.read_text() + "temporal:\n  v_std: 0.5\n")
    with pytest.raises(
        ConfigError, match=r"sim_lift_panda_head\.yaml: source\.demos_of reads sim_lift_panda's .*temporal"
    ):
        load_dataset_config("sim_lift_panda_head", conf=conf)
    (conf / "dataset" / "chained.yaml").write_text(
        "# @package _global_\ndefaults:\n  - /dataset/sim_lift_panda_head\n  - _self_\nname: chained\n"
        "source:\n  demos_of: sim_lift_panda_head\n"
    )
    head.write_text(head.read_text().replace("temporal:\n  v_std: 0.5\n", ""))
    with pytest.raises(ConfigError, match="names sim_lift_panda_head, which reads sim_lift_panda's stores itself"):
        load_dataset_config("chained", conf=conf)
