"""`python -m dexbev.results <results.duckdb> [...]`: the success grid, the suite's summary, the failures' split
and a targets file's check, as markdown tables."""

from __future__ import annotations

import argparse
from pathlib import Path

from dexbev.results.queries import failure_modes, format_table, has_view, success_grid, suite_summary
from dexbev.results.targets import check_targets, load_targets


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dexbev.results",
        description="Print the success grid (experiment x task x robot x condition) of a results file.",
    )
    parser.add_argument("db_file", type=Path)
    parser.add_argument("--like", default="%", help="SQL LIKE pattern on the experiment name, e.g. 'result_%%'")
    parser.add_argument(
        "--failures",
        action="store_true",
        help="also print where the failed episodes failed (missed reach, wrong object, missed grasp, not held, ...)",
    )
    parser.add_argument("--conditions", default=None, help="comma-separated condition columns (default: all six)")
    parser.add_argument("--summary", action="store_true", help="first the mean over tasks and robots (Tab. 2's shape)")
    parser.add_argument(
        "--targets", type=Path, default=None, help="also check the targets of a file such as conf/targets/suite.yaml"
    )
    args = parser.parse_args(argv)
    if not args.db_file.is_file():
        parser.error(f"{args.db_file}: no such results file (materialise results_db, or run an evaluation first)")
    if not has_view(args.db_file, "sim_success"):  # a fresh storage: nothing evaluated, so no table to print
        print(f"{args.db_file}: no evaluated episodes yet, so no tables (an evaluation writes them)")
        return 0
    if args.summary:
        print(suite_summary(args.db_file, args.like))
        print()
    conditions = args.conditions.split(",") if args.conditions else None
    print(success_grid(args.db_file, args.like, *([conditions] if conditions else [])))
    if args.failures:
        print()
        print(format_table(*failure_modes(args.db_file, args.like)))
    if args.targets:
        if not args.targets.is_file():
            parser.error(f"{args.targets}: no such targets file (conf/targets/ holds them)")

        checked = check_targets(args.db_file, load_targets(args.targets))
        columns = ["target", "model", "condition", "required", "cells", "value", "status"]
        print()
        print(format_table(columns, [tuple(row[c] for c in columns) for row in checked]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
