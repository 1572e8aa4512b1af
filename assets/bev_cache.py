"""`bev_cache` (per dataset): training-ready samples, and the checks on them."""

import dagster as dg
import numpy as np

from assets.aligned_episodes import aligned_episodes
from assets.lib import data_stage, png_markdown
from assets.partitions import dataset_partitions
from assets.resources import Hydra, Storage
from dexbev.results import write_rows


@data_stage(aligned_episodes, kinds={"numpy"}, code_version="2")  # 2: T_bev_base, object_state
def bev_cache(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """Training-ready, memory-mapped samples: BEV image + height, camera views, proprio, action chunks."""
    from dexbev.data.cache import build_cache
    from dexbev.data.store import EpisodeStore
    from dexbev.geometry.viz import save_png

    name = context.partition_key
    paths = storage.dataset(name)
    cfg = hydra.dataset(name)
    index = build_cache(cfg, EpisodeStore(paths.aligned), paths.cache)
    shard = paths.cache / index["shards"][0]["dir"]
    rgb = np.load(shard / "bev_rgb.npy", mmap_mode="r")[0]
    preview = save_png(paths.inspect / "bev_sample.png", np.concatenate([rgb, _height_picture(shard, cfg)], axis=1))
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
            "bev_preview": png_markdown(preview, "BEV image and height of the first sample"),
            "path": dg.MetadataValue.path(str(paths.cache)),
        },
    )


def _height_picture(shard, cfg) -> np.ndarray:
    """The first sample's BEV height map, colour-mapped, beside its BEV image."""
    from dexbev.geometry import BevGrid, BevImage
    from dexbev.geometry.viz import height_image

    h = np.load(shard / "bev_height.npy", mmap_mode="r")[0].astype(np.float32)
    grid = BevGrid.from_config(cfg.bev)
    return height_image(BevImage(np.zeros(h.shape + (3,), np.uint8), h, grid))


@dg.asset_check(asset=bev_cache, partitions_def=dataset_partitions, description="one sample per aligned frame")
def cache_rows_match_aligned_frames(
    context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage
) -> dg.AssetCheckResult:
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
