"""`python -m workflows.track <dataset> [...]`: opt an on-demand dataset in (or `--stop` opts it out).

Datasets marked `automation: on_demand` in conf/dataset/ (the 100-demo ones: hours of CPU each) get no
`dataset` partition from the `dataset_configs` sensor, so a fresh `dagster dev` builds none of them. Adding the
partition here (or in the UI's materialize dialog) opts one in: automation then builds its chain, and the sensor
re-runs it when its config or source changes. Uses the instance of `$DAGSTER_HOME`.
"""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("datasets", nargs="*", help="names of conf/dataset/ files")
    parser.add_argument("--stop", action="store_true", help="remove the partitions instead (stored data stays)")
    args = parser.parse_args(argv)

    import dagster as dg

    from assets.partitions import dataset_partitions
    from dexbev.config import dataset_names

    known = set(dataset_names())
    unknown = sorted(set(args.datasets) - known)
    if unknown:
        parser.error(f"no conf/dataset/ file for {unknown}; the datasets are {sorted(known)}")
    instance = dg.DagsterInstance.get()
    tracked = set(instance.get_dynamic_partitions(dataset_partitions.name))
    for name in args.datasets:
        if args.stop and name in tracked:
            instance.delete_dynamic_partition(dataset_partitions.name, name)
        elif not args.stop and name not in tracked:
            instance.add_dynamic_partitions(dataset_partitions.name, [name])
    now = sorted(instance.get_dynamic_partitions(dataset_partitions.name))
    print(f"tracked datasets ({instance.root_directory}): {', '.join(now) or 'none'}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    sys.exit(run_cli(main))
