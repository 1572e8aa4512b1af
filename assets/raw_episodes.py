"""`raw_episodes` (per dataset): the source as a canonical episode store, and its calibration check.

The stage is a graph of steps that Dagster's executor spreads over cores (multiprocess) or machines (Celery): a sim
source's seeds simulated in shards, the dataset written from them, the source's episodes ingested in shards, and the
store committed (``dexbev.data.ingest``). However they are spread, the store is the same, byte for byte.
"""

import dagster as dg

from assets.dataset_config import dataset_config
from assets.lib import data_stage_graph, mapping_key, stage_output
from assets.partitions import dataset_partitions
from assets.resources import Hydra, Sharding, Storage


def _stage(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage):
    """The config the raw store is built from (``source.demos_of``: that dataset's), and the dataset's paths."""
    from dexbev.data.stages import stores_config

    cfg = hydra.dataset(context.partition_key)
    return stores_config(cfg), storage.dataset(cfg)


@dg.op(ins={"upstream": dg.In(dg.Nothing)}, out=dg.DynamicOut(list))
def raw_generation_shards(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, sharding: Sharding):
    """A sim source's seeds still to simulate, a step per shard (none for other sources; a single shard is simulated
    in this step)."""
    from dexbev.data.ingest import generation_shards

    cfg, paths = _stage(context, hydra, storage)
    shards = generation_shards(cfg, paths.raw, paths.work, sharding.episodes)
    if len(shards) == 1:  # one shard: simulated here, without a step's start-up (`make demo`'s small datasets)
        from dexbev.data.ingest import simulate_shard

        context.log.info(f"simulated {simulate_shard(cfg, paths.work, shards[0])} episodes in this step")
        return
    for seeds in shards:
        yield dg.DynamicOutput(seeds, mapping_key=mapping_key("seeds", seeds))


@dg.op
def raw_simulate(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, seeds: list) -> int:
    """Simulate the expert from a shard of seeds."""
    from dexbev.data.ingest import simulate_shard

    cfg, paths = _stage(context, hydra, storage)
    return simulate_shard(cfg, paths.work, seeds)


@dg.op(out=dg.DynamicOut(list))
def raw_ingest_shards(
    context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, sharding: Sharding, simulated: list
):
    """The source's episodes still to ingest, a step per shard (a sim source's dataset is written here; a single
    shard is ingested in this step)."""
    from dexbev.data.ingest import raw_shards

    cfg, paths = _stage(context, hydra, storage)
    if simulated:
        context.log.info(f"simulated {sum(simulated)} episodes in {len(simulated)} steps")
    shards = raw_shards(cfg, paths.raw, paths.work, sharding.episodes)
    if len(shards) == 1:  # one shard: ingested here
        from dexbev.data.ingest import ingest_shard

        context.log.info(f"ingested {ingest_shard(cfg, paths.raw, paths.work, shards[0])} episodes in this step")
        return
    for episodes in shards:
        yield dg.DynamicOutput(episodes, mapping_key=mapping_key("episodes", episodes))


@dg.op
def raw_ingest(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, episodes: list) -> int:
    """Ingest a shard of the source's episodes into the partial store."""
    from dexbev.data.ingest import ingest_shard

    cfg, paths = _stage(context, hydra, storage)
    return ingest_shard(cfg, paths.raw, paths.work, episodes)


@dg.op(out=dg.Out(dg.Nothing))
def raw_commit(context: dg.OpExecutionContext, hydra: Hydra, storage: Storage, ingested: list):
    """Commit the store its shards wrote."""
    from dexbev.data.ingest import commit_raw

    cfg, paths = _stage(context, hydra, storage)
    store = commit_raw(cfg, paths.raw, paths.work)
    return stage_output(
        store.info.config_hash,
        {
            "episodes": len(store),
            "frames": store.info.n_frames,
            "robot": store.info.robot,
            "shard steps": len(ingested),
            "warnings": dg.MetadataValue.json(store.info.provenance.get("warnings", [])),
            "cameras": dg.MetadataValue.json(store.info.cameras),
            "path": dg.MetadataValue.path(str(paths.raw)),
        },
    )


@data_stage_graph(dataset_config, kinds={"parquet"})
def raw_episodes(upstream):
    """The source (LeRobot, MCAP or generated sim demos) as a canonical episode store."""
    simulated = raw_generation_shards(upstream).map(raw_simulate).collect()
    return raw_commit(raw_ingest_shards(simulated).map(raw_ingest).collect())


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
