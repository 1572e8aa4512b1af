"""The data stages' cost, from the Dagster instance's runs: per stage, the wall time its steps spanned, the seconds
its steps ran (summed: about their CPU time, one thread each), and the bytes it left in the storage.

    .venv/bin/python scripts/stage_table.py [--since UNIX_TIME] [--storage outputs/result]

Reads ``$DAGSTER_HOME``'s runs of raw_episodes / aligned_episodes / bev_cache (all, or those started after
``--since``) and ``du`` of the storage's folders. Markdown on stdout.
"""

from __future__ import annotations

import argparse
import os
import subprocess
from collections import defaultdict
from pathlib import Path

import dagster as dg

#: A step key's op -> the stage it belongs to (the graph-backed assets' ops, assets/raw_episodes.py, bev_cache.py).
STAGES = {
    "raw_generation_shards": "generation (plan)",
    "raw_simulate": "generation (simulate)",
    "raw_ingest_shards": "generation (write the LeRobot dataset) + ingest (plan)",
    "raw_ingest": "ingest",
    "raw_commit": "ingest (commit)",
    "aligned_episodes": "aligned",
    "cache_plan": "cache (plan)",
    "cache_build": "cache",
    "cache_commit": "cache (commit)",
}
#: The storage folders each stage writes.
FOLDERS = {"generated LeRobot datasets": "work/sources", "raw": "raw", "aligned": "aligned", "cache": "cache"}


def stage_of(step_key: str) -> str:
    """The stage of a step key such as ``raw_episodes.raw_simulate[seeds_200_209]``; any other step is a check."""
    op = step_key.split("[")[0].split(".")[-1]
    return STAGES.get(op, "asset checks")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--since", type=float, default=0.0)
    parser.add_argument("--storage", default=os.environ.get("DEXBEV_STORAGE", "outputs/result"))
    args = parser.parse_args()
    spans: dict[str, list[float]] = defaultdict(lambda: [float("inf"), 0.0])
    busy: dict[str, float] = defaultdict(float)
    steps: dict[str, int] = defaultdict(int)
    first, last = float("inf"), 0.0
    with dg.DagsterInstance.get() as instance:
        for record in instance.get_run_records():
            if record.start_time is None or record.start_time < args.since:
                continue
            for stat in instance.get_run_step_stats(record.dagster_run.run_id):
                stage = stage_of(stat.step_key)
                if stat.start_time is None or stat.end_time is None:
                    continue
                spans[stage][0] = min(spans[stage][0], stat.start_time)
                spans[stage][1] = max(spans[stage][1], stat.end_time)
                busy[stage] += stat.end_time - stat.start_time
                steps[stage] += 1
                first, last = min(first, stat.start_time), max(last, stat.end_time)
    print("| stage | steps | wall span, min | step time, min |")
    print("|---|---:|---:|---:|")
    for stage in dict.fromkeys([*STAGES.values(), "asset checks"]):
        if stage in steps:
            lo, hi = spans[stage]
            print(f"| {stage} | {steps[stage]} | {(hi - lo) / 60:.1f} | {busy[stage] / 60:.1f} |")
    if steps:
        print(f"| **all** | {sum(steps.values())} | {(last - first) / 60:.1f} | {sum(busy.values()) / 60:.1f} |")
    print()
    print("| storage | GB |")
    print("|---|---:|")
    for name, folder in FOLDERS.items():
        path = Path(args.storage) / folder
        if path.exists():
            size = int(subprocess.run(["du", "-sb", str(path)], capture_output=True, text=True).stdout.split()[0])
            print(f"| {name} (`{folder}/`) | {size / 1e9:.2f} |")


if __name__ == "__main__":
    main()
