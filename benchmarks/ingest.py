"""Reading LeRobot episodes on one core, old reader against new in one run (median of repeats), printed as a table.

    .venv/bin/python benchmarks/ingest.py [--repeats 5] [--storage outputs/bench_ingest] [--episodes 3]

It builds (once, then reuses) `sim_lift_panda`'s generated LeRobot v3.0 dataset through the real stages (two 128²
RGB-D cameras, as the suite's datasets), then times `LeRobotSource.read` over every episode with
`source.reader: lerobot` (lerobot's `LeRobotDataset.__getitem__`, frame by frame: the reader before issue 35) and
`source.reader: arrow` (the episode's Arrow rows as whole columns, PNGs decoded by OpenCV), the two on the same
opened dataset, alternating. Both give the same episodes (tests/data/test_lerobot_fast.py). A third row times the
whole raw stage (`ingest`, reading + validation + the store's Parquet writer) with the Arrow reader.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import _common  # first: it sets the thread counts before numpy and torch load
from omegaconf import OmegaConf

from dexbev.config import replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.ingest import ingest
from dexbev.data.sources.hf_scratch import scratch_hf_cache
from dexbev.data.sources.lerobot import LeRobotSource
from dexbev.data.sources.sim import generated_mapping
from dexbev.pipeline import run
from dexbev.robots import load_robot

_common.pin_one_core()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--storage", type=Path, default=Path("outputs/bench_ingest"))
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    overrides = [f"source.n_episodes={args.episodes}"]
    run("sim_lift_panda", args.storage, overrides, stages=("raw",), progress=False)
    root = args.storage / "work" / "sources" / "dexbev" / "sim_lift_panda"
    robot = load_robot("panda")
    mapping = OmegaConf.to_container(generated_mapping(root, robot, "sim_lift_panda"))
    times = {"lerobot": [], "arrow": []}
    with scratch_hf_cache(args.storage / "work"):
        sources = {r: LeRobotSource(OmegaConf.create({**mapping, "reader": r}), robot) for r in times}
        frames = sum(b - a for a, b in sources["arrow"]._ranges.values())
        for source in sources.values():  # warm: page cache, lazy imports
            source.read(0)
        for _ in range(args.repeats):
            for reader, source in sources.items():
                start = time.perf_counter()
                for i in source.episode_indices():
                    source.read(i)
                times[reader].append(time.perf_counter() - start)
    cfg = replace_sections(load_dataset_config("sim_lift_panda", overrides), source=mapping)
    stage = []
    for _ in range(args.repeats):
        scratch = Path(tempfile.mkdtemp(prefix="bench-ingest-"))
        start = time.perf_counter()
        ingest(cfg, scratch / "raw", scratch / "work", progress=False)
        stage.append(time.perf_counter() - start)
        shutil.rmtree(scratch)
    old, new = statistics.median(times["lerobot"]), statistics.median(times["arrow"])
    whole = statistics.median(stage)
    print(
        f"\n{frames} frames ({args.episodes} episodes, 2 RGB-D cameras at 128x128), one core, "
        f"median of {args.repeats}\n"
    )
    _common.print_table(
        ["reader", "ms per frame", "frames/s", "vs lerobot"],
        [
            [
                "`reader: lerobot` (LeRobotDataset.__getitem__, before)",
                f"{1e3 * old / frames:.2f}",
                f"{frames / old:.0f}",
                "1.00x",
            ],
            [
                "`reader: arrow` (Arrow columns, OpenCV PNG)",
                f"{1e3 * new / frames:.2f}",
                f"{frames / new:.0f}",
                f"{old / new:.1f}x",
            ],
            [
                "the raw stage, `ingest`, with `reader: arrow` (open + read + validate + write)",
                f"{1e3 * whole / frames:.2f}",
                f"{frames / whole:.0f}",
                f"{old / whole:.1f}x",
            ],
        ],
    )


if __name__ == "__main__":
    main()
