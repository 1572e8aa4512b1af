"""`bev_cache` (per dataset): training-ready samples, and the checks on them.

A graph of steps, like the raw stage: the aligned episodes' shards built in shards of ``Sharding.episodes`` that
Dagster's executor spreads over cores or machines, then the index committed (``dexbev.data.cache_build``).
"""

import dagster as dg
import numpy as np

from assets.aligned_episodes import aligned_episodes
from assets.lib import data_stage_graph, mapping_key, png_markdown, stage_output
from assets.partitions import dataset_partitions
from assets.resources import Hydra, Sharding, Storage
from dexbev.results import write_rows


def _stage(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage):
    from dexbev.data.store import EpisodeStore

    cfg = hydra.dataset(context.partition_key)
    paths = storage.dataset(cfg)
    return cfg, EpisodeStore(paths.aligned), paths


@dg.op(ins={"upstream": dg.In(dg.Nothing)}, out=dg.DynamicOut(list))
def cache_plan(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, sharding: Sharding):
    """The aligned episodes whose shards are still to build, a step per shard of them (a single shard is built in
    this step)."""
    from dexbev.data.cache_build import cache_shards

    cfg, aligned, paths = _stage(context, hydra, storage)
    shards = cache_shards(cfg, aligned, paths.cache, sharding.episodes)
    if len(shards) == 1:  # one shard: built here, without a step's start-up
        from dexbev.data.cache_build import build_cache_shard

        context.log.info(f"built {build_cache_shard(cfg, aligned, paths.cache, shards[0])} episodes in this step")
        return
    for positions in shards:
        yield dg.DynamicOutput(positions, mapping_key=mapping_key("episodes", positions))


@dg.op
def cache_build(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, positions: list) -> int:
    """Build the cache shards of some aligned episodes."""
    from dexbev.data.cache_build import build_cache_shard

    cfg, aligned, paths = _stage(context, hydra, storage)
    return build_cache_shard(cfg, aligned, paths.cache, positions)


@dg.op(out=dg.Out(dg.Nothing))
def cache_commit(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, built: list):
    """Write the cache's index, its preview and its row of the `datasets` table."""
    from dexbev.data.cache_build import commit_cache
    from dexbev.geometry.viz import save_png

    cfg, aligned, paths = _stage(context, hydra, storage)
    name = context.partition_key
    index = commit_cache(cfg, aligned, paths.cache)
    shard = paths.cache / index["shards"][0]["dir"]
    preview = save_png(paths.inspect / "bev_sample.png", np.concatenate(_preview(shard, cfg, index["storage"]), axis=1))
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
    return stage_output(
        index["config_hash"],
        {
            "samples": index["samples"],
            "episodes": len(index["shards"]),
            "shard steps": len(built),
            "tasks": dg.MetadataValue.json(index["tasks"]),
            "bev_preview": png_markdown(
                preview, "the first sample's BEV (unobserved purple, the robot layer orange) and its height"
            ),
            "observed_coverage": float(index["observed"]["mean"]),
            "robot_layer": bool(index["grid"].get("robot_layer", False)),
            "path": dg.MetadataValue.path(str(paths.cache)),
        },
    )


# 2: T_bev_base, object_state; 3: the robot layer; 4: masks
@data_stage_graph(aligned_episodes, kinds={"numpy"}, code_version="4")
def bev_cache(upstream):
    """Training-ready, memory-mapped samples: BEV image + height, camera views, proprio, action chunks."""
    return cache_commit(cache_plan(upstream).map(cache_build).collect())


def _preview(shard, cfg, storage: dict) -> list[np.ndarray]:
    """The first sample's BEV (unobserved cells and the robot layer marked) and its colour-mapped height map."""
    from dexbev.data.cache_rows import open_field
    from dexbev.geometry import BevGrid, BevImage
    from dexbev.geometry.viz import bev_picture, height_image

    def first(field: str) -> np.ndarray:
        return open_field(shard, field, storage.get(field, "npy"))[0]

    h = first("bev_height").astype(np.float32)
    bev = BevImage(first("bev_rgb"), h, BevGrid.from_config(cfg.bev))
    top = first("bev_robot")[..., 0].astype(np.float32) if "bev_robot" in storage else None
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
