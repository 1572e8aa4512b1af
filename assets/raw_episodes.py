"""`raw_episodes` (per dataset): the source as a canonical episode store, and its calibration check."""

import dagster as dg

from assets.dataset_config import dataset_config
from assets.lib import data_stage
from assets.partitions import dataset_partitions
from assets.resources import Hydra, Storage


@data_stage(dataset_config, kinds={"parquet"})
def raw_episodes(context: dg.AssetExecutionContext, hydra: Hydra, storage: Storage) -> dg.MaterializeResult:
    """The source (LeRobot, MCAP or generated sim demos) as a canonical episode store."""
    from dexbev.data.ingest import ingest
    from dexbev.data.stages import stores_config

    cfg = hydra.dataset(context.partition_key)
    paths = storage.dataset(cfg)
    store = ingest(stores_config(cfg), paths.raw, paths.work)  # source.demos_of: that dataset's store
    return dg.MaterializeResult(
        data_version=dg.DataVersion(store.info.config_hash),
        metadata={
            "episodes": len(store),
            "frames": store.info.n_frames,
            "robot": store.info.robot,
            "warnings": dg.MetadataValue.json(store.info.provenance.get("warnings", [])),
            "cameras": dg.MetadataValue.json(store.info.cameras),
            "path": dg.MetadataValue.path(str(paths.raw)),
        },
    )


@dg.asset_check(asset=raw_episodes, partitions_def=dataset_partitions, description="rigid extrinsics, plausible K")
def calibration_sanity(context: dg.AssetCheckExecutionContext, hydra: Hydra, storage: Storage) -> dg.AssetCheckResult:
    from dexbev.data.store import EpisodeStore
    from dexbev.geometry import check_intrinsics, check_transform

    store = EpisodeStore(storage.dataset(hydra.dataset(context.partition_key)).raw)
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
                    problems.append(
                        f"{where}: implausible K (fx={K[0, 0]:.1f}, cx={K[0, 2]:.1f}, cy={K[1, 2]:.1f} for {w}x{h})"
                    )
                checked += 1
    return dg.AssetCheckResult(
        passed=not problems, metadata={"checked": checked, "problems": dg.MetadataValue.json(problems[:20])}
    )
