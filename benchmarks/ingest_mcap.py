"""Ingesting ROS 2 MCAP logs on one core: reading them, and the whole raw stage, in one run.

    .venv/bin/python benchmarks/ingest_mcap.py [--repeats 5] [--storage outputs/bench_ingest] [--episodes 3]

It builds (once, then reuses) `sim_lift_panda`'s raw store through the real stages, writes each episode as a
ROS 2 MCAP log with the real mcap writer (`write_episode_mcap`: two 128² cameras' colour, 32FC1 depth and
CameraInfo, `/joint_states`, `/tf`, zstd chunks), then times `McapSource.read` over every log (zstd, CRCs, `mcap_ros2`'s
CDR decoding, the tf buffer, time matching; the reference row) and the whole raw stage (`ingest`: the same
reading, then validation and the store's Parquet writer), CPU time, one core. A direct CDR read of
`sensor_msgs/Image` was tried and dropped: `mcap_ros2` already takes an image's bytes in one slice, and the
direct read changed the reading's time by under 5%.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import _common  # first: it sets the thread counts before numpy and torch load

from dexbev.config import replace_sections
from dexbev.data.checks import load_dataset_config
from dexbev.data.ingest import ingest
from dexbev.data.sources.mcap import McapSource
from dexbev.data.sources.mcap_writer import write_episode_mcap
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
    raw = EpisodeStore(args.storage / "raw" / "sim_lift_panda")
    robot = load_robot("panda")
    logs = args.storage / "mcap"
    logs.mkdir(exist_ok=True)
    files = [write_episode_mcap(raw.read(i), logs / f"episode_{i}.mcap", robot) for i in range(len(raw))]
    frames = sum(raw.read(i).n_frames for i in range(len(raw)))
    mapping = {
        "type": "mcap",
        "files": [str(f) for f in files],
        "world_frame": "world",
        "base_frame": "base_link",
        "tolerance_s": 0.01,
        "topics": {"joint_states": "/joint_states", "task": "/task"},
        "cameras": {
            c: {"image": f"/{c}/color", "depth": f"/{c}/depth", "camera_info": f"/{c}/camera_info"}
            for c in raw.info.cameras
        },
    }
    cfg = replace_sections(load_dataset_config("sim_lift_panda", overrides), source=mapping)
    source = McapSource(cfg.source, robot)
    for i in source.episode_indices():  # warm: page cache, lazy imports, the robot model
        source.read(i)
    reading = []
    for _ in range(args.repeats):
        start = time.process_time()
        for i in source.episode_indices():
            source.read(i)
        reading.append(time.process_time() - start)
    stage = []
    for _ in range(args.repeats):
        scratch = Path(tempfile.mkdtemp(prefix="bench-ingest-mcap-"))
        start = time.process_time()
        ingest(cfg, scratch / "raw", scratch / "work", progress=False)
        stage.append(time.process_time() - start)
        shutil.rmtree(scratch)
    read, whole = statistics.median(reading), statistics.median(stage)
    print(
        f"\n{frames} frames ({len(files)} logs, 2 RGB-D cameras at 128x128), one core, CPU time, "
        f"median of {args.repeats}\n"
    )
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
