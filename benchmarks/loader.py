"""BEV-cache loader throughput on one core, printed as a table (median of repeats; ratio vs references).

    .venv/bin/python benchmarks/loader.py [--repeats 5] [--storage outputs/bench]

It builds (once, then reuses) a sim dataset through the real stages at 224x224 camera images and
``cache.view_size=[224, 224]``, then times ``BevCacheDataset.__getitem__`` in a shuffled order:

* BEV-only samples (BEV RGB + height, proprio, arm mask, action chunk, task id);
* full samples (plus every camera's RGB, float16 vertex map, K and T_bev_cam);
* the memory-copy bound of each: bytes per sample / ``np.copyto`` bandwidth (256 MiB buffers);
* lerobot's ``LeRobotDataset.__getitem__`` on the same frames of the source dataset;
* from a cold page cache (the cache's files evicted with ``posix_fadvise(DONTNEED)`` before each pass), full
  samples read by ``NpyRows`` (one ``pread`` of a row's bytes) against plain ``np.load(mmap_mode="r")`` rows, with
  the bytes the disk read per sample (``/proc/self/io``): a memory map's page fault reads the device's read-ahead
  window around each row (``/sys/block/*/queue/read_ahead_kb``), the cost of caches larger than RAM.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import _common  # first: it sets the thread counts before numpy and torch load
import numpy as np

from dexbev.data.loader import BevCacheDataset
from dexbev.paths import DatasetPaths
from dexbev.pipeline import run

_common.pin_one_core()

OVERRIDES = ["source.n_episodes=2", "source.image_size=[224,224]", "cache.view_size=[224,224]"]


def copy_bandwidth(repeats: int, size: int = 256 << 20) -> float:
    """Bytes per second of ``np.copyto`` between two preallocated buffers (median)."""
    src = np.ones(size, np.uint8)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        np.copyto(dst, src)
        times.append(time.perf_counter() - t)
    return size / float(np.median(times))


def samples_per_second(ds, order: np.ndarray, repeats: int) -> float:
    for i in order:  # warm the page cache and the maps
        ds[int(i)]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for i in order:
            ds[int(i)]
        times.append(time.perf_counter() - t)
    return len(order) / float(np.median(times))


class MemmapRows:
    """The reference row reader: a plain ``np.load(mmap_mode="r")`` map, a row copied out (the loader before)."""

    def __init__(self, rows):
        self.path, self.rows = rows.path, np.load(rows.path, mmap_mode="r").view(np.ndarray)

    def __getitem__(self, row: int) -> np.ndarray:
        return np.array(self.rows[row])


def evict(ds) -> None:
    """Drop the dataset's files from the page cache (clean pages; no root needed)."""
    for shard in ds._shards:
        for rows in shard.values():
            fd = os.open(rows.path, os.O_RDONLY)
            try:
                os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
            finally:
                os.close(fd)


def disk_bytes_read() -> int:
    with open("/proc/self/io") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("read_bytes"))


def cold_rate(ds, order: np.ndarray, repeats: int) -> tuple[float, float]:
    """Samples per second and disk bytes read per sample, each pass from a cold page cache (medians)."""
    rates, reads = [], []
    for _ in range(repeats):
        evict(ds)
        before, t = disk_bytes_read(), time.perf_counter()
        for i in order:
            ds[int(i)]
        rates.append(len(order) / (time.perf_counter() - t))
        reads.append((disk_bytes_read() - before) / len(order))
    return float(np.median(rates)), float(np.median(reads))


def sample_bytes(ds) -> int:
    return int(sum(v.numel() * v.element_size() for v in ds[0].values()))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--storage", default="outputs/bench")
    args = parser.parse_args(argv)
    storage = Path(args.storage)
    run("sim_lift_panda", storage, OVERRIDES, stages=("raw", "aligned", "cache"), progress=True)
    paths = DatasetPaths(storage, "sim_lift_panda")
    bev = BevCacheDataset(paths.cache)
    full = BevCacheDataset(paths.cache, views=True)
    rng = np.random.default_rng(0)
    order = rng.permutation(len(bev))
    bandwidth = copy_bandwidth(args.repeats * 4)

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = paths.work / "sources" / "dexbev" / "sim_lift_panda"
    lerobot = LeRobotDataset("dexbev/sim_lift_panda", root=source, video_backend="pyav")
    lerobot_order = order[: min(len(order), 200)]

    rows = []
    for name, ds in (("BEV-only sample", bev), ("full sample (BEV + 2 views + vertex maps)", full)):
        rate = samples_per_second(ds, order, args.repeats)
        nbytes = sample_bytes(ds)
        bound = bandwidth / nbytes
        rows.append((name, rate, nbytes, bound))
    lerobot_rate = samples_per_second(lerobot, lerobot_order, max(1, args.repeats // 2))

    print(f"\nLoader throughput, one core, {len(bev)} samples, median of {args.repeats} shuffled passes")
    print(f"np.copyto bandwidth: {bandwidth / 1e9:.2f} GB/s\n")
    table = [(n, f"{r:,.0f}", f"{b:,}", f"{c:,.0f}", f"{c / r:.2f}", f"{r / lerobot_rate:.0f}x") for n, r, b, c in rows]
    table.append(
        ("lerobot LeRobotDataset.__getitem__, same frames (decoded images)", f"{lerobot_rate:,.0f}", "", "", "", "1x")
    )
    _common.print_table(
        ["samples", "per s", "bytes/sample", "copy bound per s", "time / copy bound", "vs lerobot __getitem__"], table
    )

    cold = order[: min(len(order), 64)]
    pread = cold_rate(full, cold, args.repeats)
    mapped = BevCacheDataset(paths.cache, views=True)
    mapped._shards = [{k: MemmapRows(v) for k, v in shard.items()} for shard in mapped._shards]
    memmap = cold_rate(mapped, cold, args.repeats)
    nbytes = sample_bytes(full)
    print(f"\nFull samples from a cold page cache, {len(cold)} shuffled, median of {args.repeats} passes")
    print(f"read-ahead: {read_ahead_kb()}\n")
    _common.print_table(
        ["reader", "per s", "disk bytes read / sample", "/ sample's own bytes", "speed vs mmap"],
        [
            (name, f"{r:,.0f}", f"{b:,.0f}", f"{b / nbytes:.1f}", f"{r / memmap[0]:.2f}x")
            for name, (r, b) in (("NpyRows (pread)", pread), ("np.load(mmap_mode='r') rows", memmap))
        ],
    )
    return 0


def read_ahead_kb() -> str:
    found = sorted(Path("/sys/block").glob("*/queue/read_ahead_kb"))
    return ", ".join(f"{p.parts[3]} {p.read_text().strip()} KB" for p in found) or "unknown"


if __name__ == "__main__":
    raise SystemExit(main())
