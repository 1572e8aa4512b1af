"""One dataset through every data stage: raw -> aligned -> BEV cache (+ the inspector), from the CLI.

    python -m dexbev.pipeline sim_lift_panda [--storage outputs/store] [--stages raw,aligned,cache,inspect] \\
        [--debug] [overrides...]

This driver sits above the layers it drives (``dexbev.data`` for ingestion and the cache,
``dexbev.align`` for alignment). Every path derives from a validated dataset name under one storage
root (``dexbev.paths.DatasetPaths``); the Dagster assets (``assets/``) call the same stage functions
with the same paths. Errors end in one paragraph (``dexbev.cli``); ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dexbev.align.inspector import write_inspection
from dexbev.align.stage import align
from dexbev.data.cache_build import build_cache
from dexbev.data.checks import load_dataset_config
from dexbev.data.ingest import ingest
from dexbev.data.stages import dataset_paths, stores_config
from dexbev.data.store import EpisodeStore
from dexbev.paths import DatasetPaths, default_storage

STAGES = ("raw", "aligned", "cache", "inspect")


def run(name: str, storage: Path | None = None, overrides=(), stages=STAGES, progress: bool = True) -> dict:
    """Run the requested stages for one dataset; returns what each produced."""

    cfg = load_dataset_config(name, overrides)
    paths = dataset_paths(Path(storage or default_storage()), cfg)
    stores = stores_config(cfg)  # a dataset with source.demos_of builds (or reuses) that dataset's stores
    out: dict = {}
    if "raw" in stages:
        out["raw"] = ingest(stores, paths.raw, paths.work, progress)
    if "aligned" in stages:
        out["aligned"] = align(stores, out.get("raw") or EpisodeStore(paths.raw), paths.aligned, progress)
    if "cache" in stages:
        out["cache"] = build_cache(
            cfg, out.get("aligned") or EpisodeStore(paths.aligned), paths.cache, progress=progress
        )
    if "inspect" in stages:
        out["inspect"] = write_inspection(cfg, out.get("aligned") or EpisodeStore(paths.aligned), paths.inspect)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("--storage", type=Path, default=None)
    parser.add_argument("--stages", default=",".join(STAGES))
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides of the dataset config, e.g. source.n_episodes=2")
    args = parser.parse_intermixed_args(argv)
    stages = tuple(s.strip() for s in args.stages.split(","))
    unknown = set(stages) - set(STAGES)
    if unknown:
        parser.error(f"unknown stages {sorted(unknown)}; choose from {STAGES}")
    out = run(args.dataset, args.storage, args.overrides, stages)
    paths = DatasetPaths(Path(args.storage or default_storage()), args.dataset)  # its own cache
    for stage in ("raw", "aligned"):
        if stage in out:
            print(f"{stage}: {out[stage].root} ({len(out[stage])} episodes, {out[stage].info.n_frames} frames)")
    if "cache" in out:
        print(f"cache: {paths.cache} ({out['cache']['samples']} samples)")
    if "inspect" in out:
        print(f"inspect: {out['inspect']['recording']} (open with `rerun <file>`), preview {out['inspect']['preview']}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
