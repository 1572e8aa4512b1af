"""Reading LeRobot episodes on one core, old reader against new in one run (median of repeats), printed as a table.

    .venv/bin/python benchmarks/ingest.py [--repeats 5] [--storage outputs/bench_ingest] [--episodes 3]

It builds (once, then reuses) `sim_lift_panda`'s generated LeRobot v3.0 dataset through the real stages (two 128²
RGB-D cameras, as the suite's datasets), then times `LeRobotSource.read` over every episode with
`source.reader: lerobot` (lerobot's `LeRobotDataset.__getitem__`, frame by frame: the reader before issue 35) and
`source.reader: arrow` (the episode's Arrow rows as whole columns, PNGs decoded by OpenCV), the two on the same
opened dataset, alternating. Both give the same episodes (tests/data/test_lerobot_fast.py). A third row times the
whole raw stage (`ingest`, reading + validation + the store's Parquet writer) with the Arrow reader.

The MCAP table writes the same episodes as ROS 2 MCAP logs with the real mcap writer (`write_episode_mcap`: colour,
32FC1 depth and CameraInfo per camera, `/joint_states`, `/tf`, zstd chunks) and times `McapSource.read` over every
log (zstd, CRCs, `mcap_ros2`'s CDR decoding, the tf buffer, time matching) and the whole raw stage, in CPU time. A
direct CDR read of `sensor_msgs/Image` was tried and dropped: `mcap_ros2` already takes an image's bytes in one
slice, and the direct read changed the reading's time by 4%.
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
from dexbev.data.sources.mcap import McapSource
from dexbev.data.sources.mcap_writer import write_episode_mcap, written_source
from dexbev.data.sources.sim import generated_mapping
from dexbev.data.store import EpisodeStore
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

    mcap(args, overrides)


def mcap(args, overrides: list[str]) -> None:
    """Reading the same episodes from ROS 2 MCAP logs, and the whole raw stage (CPU time, one core)."""
    raw = EpisodeStore(args.storage / "raw" / "sim_lift_panda")
    robot = load_robot("panda")
    logs = args.storage / "mcap"
    logs.mkdir(exist_ok=True)
    files = [write_episode_mcap(raw.read(i), logs / f"episode_{i}.mcap", robot) for i in range(len(raw))]
    frames = sum(raw.read(i).n_frames for i in range(len(raw)))
    cfg = replace_sections(
        load_dataset_config("sim_lift_panda", overrides), source=written_source(files, raw.info.cameras)
    )
    source = McapSource(cfg.source, robot)
    for i in source.episode_indices():  # warm: page cache, lazy imports, the robot model
        source.read(i)
    reading, stage = [], []
    for _ in range(args.repeats):
        start = time.process_time()
        for i in source.episode_indices():
            source.read(i)
        reading.append(time.process_time() - start)
        scratch = Path(tempfile.mkdtemp(prefix="bench-ingest-mcap-"))
        start = time.process_time()
        ingest(cfg, scratch / "raw", scratch / "work", progress=False)
        stage.append(time.process_time() - start)
        shutil.rmtree(scratch)
    read, whole = statistics.median(reading), statistics.median(stage)
    print(f"\nMCAP: {frames} frames ({len(files)} logs), one core, CPU time, median of {args.repeats}\n")
    _common.print_table(
        ["MCAP ingest", "ms per frame", "frames/s", "vs reading"],
        [
            ["reading: `McapSource.read` (reference)", f"{1e3 * read / frames:.2f}", f"{frames / read:.0f}", "1.00x"],
            [
                "the raw stage, `ingest` (read + validate + write)",
                f"{1e3 * whole / frames:.2f}",
                f"{frames / whole:.0f}",
                f"{read / whole:.2f}x",
            ],
        ],
    )


if __name__ == "__main__":
    main()
