"""Per-dataset stages: dataset_config -> raw_episodes -> aligned_episodes -> bev_cache, and their checks.

Each asset reads its config, calls one `dexbev` stage, and returns metadata; the stages themselves
skip work whose config hash is unchanged and resume after a crash (docs/data.md).
"""


import numpy as np
import dagster as dg
from omegaconf import OmegaConf

from assets.lib import DATA_STAGE, markdown_table, png_markdown
from assets.partitions import dataset_partitions
from dexbev.config import config_hash
from dexbev.io import write_text
from dexbev.results import write_rows
from workflows.resources import Hydra, Storage

GROUP = "data"


@dg.asset(partitions_def=dataset_partitions, automation_condition=DATA_STAGE, group_name=GROUP, code_version="1",
          kinds={"hydra"})
def dataset_config(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """The dataset's resolved Hydra config (with its robot, calibration and BEV settings). Its data
    version is the config's hash, so editing a robot's config changes exactly the datasets that use it."""
    name = context.partition_key
    cfg = hydra.dataset(name)
    digest = config_hash(cfg)
    path = write_text(storage.path / "configs" / f"{name}.yaml", OmegaConf.to_yaml(cfg))
    return dg.MaterializeResult(
        data_version=dg.DataVersion(digest),
        metadata={"robot": cfg.robot.name, "source": cfg.source.type, "bev_frame": cfg.bev.frame, "config_hash": digest,
                  "path": dg.MetadataValue.path(str(path)), "config": dg.MetadataValue.md(f"```yaml\n{OmegaConf.to_yaml(cfg)}```")},
    )


@dg.asset(partitions_def=dataset_partitions, deps=[dataset_config], automation_condition=DATA_STAGE, group_name=GROUP,
          code_version="1", kinds={"parquet"})
def raw_episodes(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """The source (LeRobot, MCAP or generated sim demos) as a canonical episode store."""
    from dexbev.data.ingest import ingest

    name = context.partition_key
    paths = storage.dataset(name)
    store = ingest(hydra.dataset(name), paths.raw, paths.work)
    return dg.MaterializeResult(
        data_version=dg.DataVersion(store.info.config_hash),
        metadata={"episodes": len(store), "frames": store.info.n_frames, "robot": store.info.robot,
                  "cameras": dg.MetadataValue.json(store.info.cameras), "path": dg.MetadataValue.path(str(paths.raw))},
    )


@dg.asset(partitions_def=dataset_partitions, deps=[raw_episodes], automation_condition=DATA_STAGE, group_name=GROUP,
          code_version="1", kinds={"parquet", "rerun"})
def aligned_episodes(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """Spatially and temporally aligned episodes in the BEV frame, with the Rerun inspector recording."""
    from dexbev.align.inspector import write_inspection
    from dexbev.align.stage import align
    from dexbev.data.store import EpisodeStore

    name = context.partition_key
    cfg = hydra.dataset(name)
    paths = storage.dataset(name)
    store = align(cfg, EpisodeStore(paths.raw), paths.aligned)
    inspection = write_inspection(cfg, store, paths.inspect)
    rows = [alignment_row(name, e) for e in store.info.episodes]
    write_rows(storage.results, "alignment", name, rows)
    prov = store.info.provenance
    return dg.MaterializeResult(
        data_version=dg.DataVersion(store.info.config_hash),
        metadata={
            "episodes": len(store), "frames": store.info.n_frames,
            "alignment_preview": png_markdown(inspection["preview"], "alignment preview"),
            "recording": dg.MetadataValue.path(inspection["recording"]),
            "chunk_cv_before": float(prov["temporal"]["chunk_cv_before"]),
            "chunk_cv_after": float(prov["temporal"]["chunk_cv_after"]),
            "duration_before_s": float(prov["temporal"]["duration_before_s"]),
            "duration_after_s": float(prov["temporal"]["duration_after_s"]),
            "tcp_offset": dg.MetadataValue.json(prov["tcp_offset"]),
            "icp": dg.MetadataValue.json(prov["icp"]),
            "per_episode": markdown_table(rows, ["episode", "frames", "duration_before_s", "duration_after_s",
                                                 "chunk_cv_before", "chunk_cv_after", "tcp_offset_max_m"]),
        },
    )


def alignment_row(dataset: str, entry: dict) -> dict:
    m = entry["meta"]
    icp = list(m["icp"].values())
    return {
        "dataset": dataset, "episode": int(entry["index"]), "frames": int(entry["frames"]),
        "duration_before_s": m["temporal"]["duration_before_s"], "duration_after_s": m["temporal"]["duration_after_s"],
        "frames_dropped": m["temporal"]["frames_dropped"],
        "chunk_cv_before": m["temporal"]["chunk_cv_before"], "chunk_cv_after": m["temporal"]["chunk_cv_after"],
        "tcp_offset_max_m": m["tcp_offset"].get("position_max_m"),
        "icp_fitness_after_min": min((r["fitness_after"] for r in icp), default=None),
    }


@dg.asset(partitions_def=dataset_partitions, deps=[aligned_episodes], automation_condition=DATA_STAGE, group_name=GROUP,
          code_version="1", kinds={"numpy"})
def bev_cache(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """Training-ready, memory-mapped samples: BEV image + height, camera views, proprio, action chunks."""
    from dexbev.data.cache import build_cache
    from dexbev.data.store import EpisodeStore
    from dexbev.viz import save_png

    name = context.partition_key
    paths = storage.dataset(name)
    index = build_cache(hydra.dataset(name), EpisodeStore(paths.aligned), paths.cache)
    shard = paths.cache / index["shards"][0]["dir"]
    rgb = np.load(shard / "bev_rgb.npy", mmap_mode="r")[0]
    preview = save_png(paths.inspect / "bev_sample.png", np.concatenate([rgb, _height_picture(shard, hydra.dataset(name))], axis=1))
    write_rows(storage.results, "datasets", name, [{
        "dataset": name, "robot": index["robot"], "episodes": len(index["shards"]), "samples": index["samples"],
        "tasks": len(index["tasks"]), "cache": str(paths.cache),
    }])
    return dg.MaterializeResult(
        data_version=dg.DataVersion(index["config_hash"]),
        metadata={"samples": index["samples"], "episodes": len(index["shards"]), "tasks": dg.MetadataValue.json(index["tasks"]),
                  "bev_preview": png_markdown(preview, "BEV image and height of the first sample"),
                  "path": dg.MetadataValue.path(str(paths.cache))},
    )


def _height_picture(shard, cfg) -> np.ndarray:
    """The first sample's BEV height map, colour-mapped, beside its BEV image."""
    from dexbev.geometry import BevGrid, BevImage
    from dexbev.viz import height_image

    h = np.load(shard / "bev_height.npy", mmap_mode="r")[0].astype(np.float32)
    grid = BevGrid(float(cfg.bev.extent), int(cfg.bev.resolution), float(cfg.bev.z_min), float(cfg.bev.z_max))
    return height_image(BevImage(np.zeros(h.shape + (3,), np.uint8), h, grid))


# ----------------------------------------------------------------------------------------------
# Checks


@dg.asset_check(asset=raw_episodes, partitions_def=dataset_partitions, description="rigid extrinsics, plausible K")
def calibration_sanity(context: dg.AssetCheckExecutionContext, storage: Storage) -> dg.AssetCheckResult:
    from dexbev.data.store import EpisodeStore
    from dexbev.geometry import check_intrinsics, check_transform

    store = EpisodeStore(storage.dataset(context.partition_key).raw)
    problems, checked = [], 0
    for i in range(len(store)):
        ep = store.read(i)
        for cam, c in ep.cameras.items():
            h, w = c.size
            for f in {0, ep.n_frames - 1}:
                where = f"episode {ep.index} frame {f} camera {cam}"
                try:
                    K = check_intrinsics(c.K[f], where)
                    check_transform(c.T_ref_cam[f], where)
                except ValueError as err:
                    problems.append(str(err))
                    continue
                if not (0.2 * w < K[0, 0] < 10 * w and -0.5 <= K[0, 2] <= w - 0.5 and -0.5 <= K[1, 2] <= h - 0.5):
                    problems.append(f"{where}: implausible K (fx={K[0, 0]:.1f}, cx={K[0, 2]:.1f}, cy={K[1, 2]:.1f} for {w}x{h})")
                checked += 1
    return dg.AssetCheckResult(passed=not problems, metadata={"checked": checked, "problems": dg.MetadataValue.json(problems[:20])})


@dg.asset_check(asset=aligned_episodes, partitions_def=dataset_partitions, description="strictly increasing timestamps and tau")
def timelines_monotonic(context: dg.AssetCheckExecutionContext, storage: Storage) -> dg.AssetCheckResult:
    import duckdb

    from dexbev.data.store import EpisodeStore

    store = EpisodeStore(storage.dataset(context.partition_key).aligned)
    bad = duckdb.sql(
        "SELECT episode_index, frame_index FROM (SELECT episode_index, frame_index, "
        "timestamp - lag(timestamp) OVER w AS dt, tau - lag(tau) OVER w AS dtau "
        f"FROM '{store.parquet_glob}' WINDOW w AS (PARTITION BY episode_index ORDER BY frame_index)) "
        "WHERE dt <= 0 OR dtau <= 0 ORDER BY 1, 2 LIMIT 20"
    ).fetchall()
    return dg.AssetCheckResult(passed=not bad, metadata={"violations": dg.MetadataValue.json([list(b) for b in bad])})


@dg.asset_check(asset=aligned_episodes, partitions_def=dataset_partitions,
                description="BEV images of the same frame from different cameras agree where both see the scene")
def bev_view_invariance(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    from itertools import combinations

    from dexbev.data.store import EpisodeStore
    from dexbev.geometry import BevGrid, CameraView, bev_consistency, bev_from_views

    cfg = hydra.dataset(context.partition_key)
    grid = BevGrid(float(cfg.bev.extent), int(cfg.bev.resolution), float(cfg.bev.z_min), float(cfg.bev.z_max))
    store = EpisodeStore(storage.dataset(context.partition_key).aligned)
    pairs = []
    for i in range(len(store)):
        ep = store.read(i)
        bevs = {n: bev_from_views([CameraView(c.rgb[0], c.depth[0], c.K[0], c.T_ref_cam[0], n)], grid)
                for n, c in ep.cameras.items() if c.depth is not None}
        for a, b in combinations(sorted(bevs), 2):
            r = bev_consistency(bevs[a], bevs[b])
            if r.cells_both >= 50:
                pairs.append({"episode": ep.index, "views": f"{a}/{b}", "cells_both": r.cells_both,
                              "height_mae_m": r.height_mae, "iou": r.iou})
    worst = max((p["height_mae_m"] for p in pairs), default=0.0)
    return dg.AssetCheckResult(
        passed=worst < 0.01, severity=dg.AssetCheckSeverity.WARN,
        metadata={"worst_height_mae_m": float(worst), "pairs": markdown_table(pairs, ["episode", "views", "cells_both", "height_mae_m", "iou"])},
    )


@dg.asset_check(asset=bev_cache, partitions_def=dataset_partitions, description="one sample per aligned frame")
def cache_rows_match_aligned_frames(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    from dexbev.data.cache import load_cache_index
    from dexbev.data.store import EpisodeStore

    paths = storage.dataset(context.partition_key)
    index = load_cache_index(paths.cache)
    frames = EpisodeStore(paths.aligned).info.n_frames
    spacing = hydra.dataset(context.partition_key).cache.sample_spacing_s
    passed = index["samples"] == frames if spacing is None else 0 < index["samples"] <= frames
    return dg.AssetCheckResult(passed=passed, metadata={"samples": index["samples"], "aligned_frames": frames})


@dg.asset_check(asset=bev_cache, partitions_def=dataset_partitions, description="no NaN or inf in proprio and actions")
def actions_finite(context: dg.AssetCheckExecutionContext, storage: Storage) -> dg.AssetCheckResult:
    from dexbev.data.cache import load_cache_index

    root = storage.dataset(context.partition_key).cache
    bad = []
    for shard in load_cache_index(root)["shards"]:
        for field in ("actions", "proprio"):
            a = np.load(root / shard["dir"] / f"{field}.npy", mmap_mode="r")
            if not np.isfinite(a).all():
                bad.append(f"episode {shard['episode_index']}: {field}")
    return dg.AssetCheckResult(passed=not bad, metadata={"bad": dg.MetadataValue.json(bad)})


ASSETS = [dataset_config, raw_episodes, aligned_episodes, bev_cache]
CHECKS = [calibration_sanity, timelines_monotonic, bev_view_invariance, cache_rows_match_aligned_frames, actions_finite]
