"""`aligned_episodes` (per dataset): spatial and temporal alignment, the inspector, and their checks."""

import dagster as dg

from assets.lib import data_stage, markdown_table, png_markdown
from assets.partitions import dataset_partitions
from assets.raw_episodes import raw_episodes
from assets.resources import Hydra, Storage
from dexbev.results import write_rows


@data_stage(raw_episodes, kinds={"parquet", "rerun"})
def aligned_episodes(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """Spatially and temporally aligned episodes in the BEV frame, with the Rerun inspector recording."""
    from dexbev.align.inspector import write_inspection
    from dexbev.align.stage import align
    from dexbev.data.stages import stores_config
    from dexbev.data.store import EpisodeStore

    name = context.partition_key
    cfg = hydra.dataset(name)
    paths = storage.dataset(cfg)
    store = align(stores_config(cfg), EpisodeStore(paths.raw), paths.aligned)  # source.demos_of: that dataset's
    inspection = write_inspection(cfg, store, paths.inspect)
    rows = [alignment_row(name, e) for e in store.info.episodes]
    write_rows(storage.results, "alignment", name, rows)
    prov = store.info.provenance
    return dg.MaterializeResult(
        data_version=dg.DataVersion(store.info.config_hash),
        metadata={
            "episodes": len(store),
            "frames": store.info.n_frames,
            "alignment_preview": png_markdown(inspection["preview"], "alignment preview"),
            "recording": dg.MetadataValue.path(inspection["recording"]),
            "chunk_cv_before": float(prov["temporal"]["chunk_cv_before"]),
            "chunk_cv_after": float(prov["temporal"]["chunk_cv_after"]),
            "duration_before_s": float(prov["temporal"]["duration_before_s"]),
            "duration_after_s": float(prov["temporal"]["duration_after_s"]),
            "tcp_offset": dg.MetadataValue.json(prov["tcp_offset"]),
            "icp": dg.MetadataValue.json(prov["icp"]),
            "warnings": dg.MetadataValue.json(prov.get("warnings", [])),
            "per_episode": markdown_table(
                rows,
                [
                    "episode",
                    "frames",
                    "duration_before_s",
                    "duration_after_s",
                    "chunk_cv_before",
                    "chunk_cv_after",
                    "tcp_offset_max_m",
                ],
            ),
        },
    )


def alignment_row(dataset: str, entry: dict) -> dict:
    m = entry["meta"]
    icp = list(m["icp"].values())
    return {
        "dataset": dataset,
        "episode": int(entry["index"]),
        "frames": int(entry["frames"]),
        "duration_before_s": m["temporal"]["duration_before_s"],
        "duration_after_s": m["temporal"]["duration_after_s"],
        "frames_dropped": m["temporal"]["frames_dropped"],
        "chunk_cv_before": m["temporal"]["chunk_cv_before"],
        "chunk_cv_after": m["temporal"]["chunk_cv_after"],
        "tcp_offset_max_m": m["tcp_offset"].get("position_max_m"),
        "icp_fitness_after_min": min((r["fitness_after"] for r in icp), default=None),
    }


@dg.asset_check(
    asset=aligned_episodes, partitions_def=dataset_partitions, description="strictly increasing timestamps and tau"
)
def timelines_monotonic(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    import duckdb

    from dexbev.data.store import EpisodeStore

    store = EpisodeStore(storage.dataset(hydra.dataset(context.partition_key)).aligned)
    bad = duckdb.sql(
        "SELECT episode_index, frame_index FROM (SELECT episode_index, frame_index, "
        "timestamp - lag(timestamp) OVER w AS dt, tau - lag(tau) OVER w AS dtau "
        f"FROM '{store.parquet_glob}' WINDOW w AS (PARTITION BY episode_index ORDER BY frame_index)) "
        "WHERE dt <= 0 OR dtau <= 0 ORDER BY 1, 2 LIMIT 20"
    ).fetchall()
    return dg.AssetCheckResult(passed=not bad, metadata={"violations": dg.MetadataValue.json([list(b) for b in bad])})


@dg.asset_check(
    asset=aligned_episodes,
    partitions_def=dataset_partitions,
    description="BEV images of the same frame from different cameras agree (mean height difference under 1 cm) where "
    "both see the scene, the robot's own pixels left out as the BEV cache leaves them out",
)
def bev_view_invariance(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    from dexbev.data.robot_layer import view_agreement
    from dexbev.data.store import EpisodeStore
    from dexbev.geometry import BevGrid
    from dexbev.robots import robot_from_config

    cfg = hydra.dataset(context.partition_key)
    robot = robot_from_config(cfg.robot, f"dataset '{cfg.name}' robot")
    pairs = view_agreement(EpisodeStore(storage.dataset(cfg).aligned), BevGrid.from_config(cfg.bev), robot)
    worst = max((p["height_mae_m"] for p in pairs), default=0.0)
    return dg.AssetCheckResult(
        passed=worst < 0.01,
        severity=dg.AssetCheckSeverity.WARN,
        metadata={
            "worst_height_mae_m": float(worst),
            "pairs": markdown_table(pairs, ["episode", "views", "robot_left_out", "cells_both", "height_mae_m", "iou"]),
        },
    )
