"""`bev_cache` (per dataset): training-ready samples, and the checks on them."""

import dagster as dg
import numpy as np

from assets.aligned_episodes import aligned_episodes
from assets.lib import data_stage, png_markdown
from assets.partitions import dataset_partitions
from assets.resources import Hydra, Storage
from dexbev.results import write_rows


@data_stage(
    aligned_episodes, kinds={"numpy"}, code_version="4"
)  # 2: T_bev_base, object_state; 3: the robot layer; 4: masks
def bev_cache(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """Training-ready, memory-mapped samples: BEV image + height, camera views, proprio, action chunks."""
    from dexbev.data.cache import build_cache
    from dexbev.data.store import EpisodeStore
    from dexbev.geometry.viz import save_png

    name = context.partition_key
    cfg = hydra.dataset(name)
    paths = storage.dataset(cfg)
    index = build_cache(cfg, EpisodeStore(paths.aligned), paths.cache)
    shard = paths.cache / index["shards"][0]["dir"]
    preview = save_png(paths.inspect / "bev_sample.png", np.concatenate(_preview(shard, cfg), axis=1))
    write_rows(
        storage.results,
        "datasets",
        name,
        [
            {
                "dataset": name,
                "robot": index["robot"],
                "episodes": len(index["shards"]),
                "samples": index["samples"],
                "tasks": len(index["tasks"]),
                "cache": str(paths.cache),
            }
        ],
    )
    return dg.MaterializeResult(
        data_version=dg.DataVersion(index["config_hash"]),
        metadata={
            "samples": index["samples"],
            "episodes": len(index["shards"]),
            "tasks": dg.MetadataValue.json(index["tasks"]),
            "bev_preview": png_markdown(
                preview, "the first sample's BEV (unobserved purple, the robot layer orange) and its height"
            ),
            "observed_coverage": float(index["observed"]["mean"]),
            "robot_layer": bool(index["grid"].get("robot_layer", False)),
            "path": dg.MetadataValue.path(str(paths.cache)),
        },
    )


def _preview(shard, cfg) -> list[np.ndarray]:
    """The first sample's BEV (unobserved cells and the robot layer marked) and its colour-mapped height map."""
    from dexbev.geometry import BevGrid, BevImage
    from dexbev.geometry.viz import bev_picture, height_image

    h = np.load(shard / "bev_height.npy", mmap_mode="r")[0].astype(np.float32)
    bev = BevImage(np.array(np.load(shard / "bev_rgb.npy", mmap_mode="r")[0]), h, BevGrid.from_config(cfg.bev))
    robot = shard / "bev_robot.npy"
    top = np.load(robot, mmap_mode="r")[0, ..., 0].astype(np.float32) if robot.exists() else None
    return [(bev_picture(bev, top) * 255).astype(np.uint8), height_image(bev)]


@dg.asset_check(asset=bev_cache, partitions_def=dataset_partitions, description="one sample per aligned frame")
def cache_rows_match_aligned_frames(
    context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage
) -> dg.AssetCheckResult:
    from dexbev.data.cache import load_cache_index
    from dexbev.data.store import EpisodeStore

    cfg = hydra.dataset(context.partition_key)
    paths = storage.dataset(cfg)
    index = load_cache_index(paths.cache)
    frames = EpisodeStore(paths.aligned).info.n_frames
    spacing = cfg.cache.sample_spacing_s
    passed = index["samples"] == frames if spacing is None else 0 < index["samples"] <= frames
    return dg.AssetCheckResult(passed=passed, metadata={"samples": index["samples"], "aligned_frames": frames})


@dg.asset_check(asset=bev_cache, partitions_def=dataset_partitions, description="no NaN or inf in proprio and actions")
def actions_finite(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    from dexbev.data.cache import load_cache_index

    root = storage.dataset(hydra.dataset(context.partition_key)).cache
    bad = []
    for shard in load_cache_index(root)["shards"]:
        for field in ("actions", "proprio"):
            a = np.load(root / shard["dir"] / f"{field}.npy", mmap_mode="r")
            if not np.isfinite(a).all():
                bad.append(f"episode {shard['episode_index']}: {field}")
    return dg.AssetCheckResult(passed=not bad, metadata={"bad": dg.MetadataValue.json(bad)})


@dg.asset_check(
    asset=bev_cache,
    partitions_def=dataset_partitions,
    description="every sample saw part of the BEV (observed coverage)",
)
def bev_observed(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    """A sample no camera saw anything of is a broken calibration or depth; the coverage is reported either way."""
    from dexbev.data.cache import load_cache_index

    index = load_cache_index(storage.dataset(hydra.dataset(context.partition_key)).cache)
    blind = [s["episode_index"] for s in index["shards"] if s["samples"] and s["observed_min"] <= 0.0]
    return dg.AssetCheckResult(
        passed=not blind,
        metadata={
            "observed_mean": float(index["observed"]["mean"]),
            "observed_min": float(index["observed"]["min"]),
            "episodes_with_a_blind_sample": dg.MetadataValue.json(blind),
        },
    )
