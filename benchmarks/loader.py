"""BEV-cache loader throughput on one core, printed as a table (median of repeats; ratio vs references).

    .venv/bin/python benchmarks/loader.py [--repeats 5] [--storage outputs/bench_loader]

It builds (once, then reuses) a sim dataset through the real stages at 224x224 camera images and
``cache.view_size=[224, 224]``, then times ``BevCacheDataset.__getitem__`` in a shuffled order:

* BEV-only samples (BEV RGB + height, proprio, arm mask, action chunk, task id);
* full samples (plus every camera's RGB, float16 vertex map, K and T_bev_cam);
* each read by ``NpyRows`` (the loader: maps without read-around, each row's pages asked for before the copy) and by
  the reference, rows of a plain ``np.load(mmap_mode="r")`` map (the loader before session 4 of issue 20);
* the memory-copy bound of each: bytes per sample / ``np.copyto`` bandwidth (256 MiB buffers);
* lerobot's ``LeRobotDataset.__getitem__`` on the same frames of the source dataset;
* from a cold page cache (the cache's files evicted with ``posix_fadvise(DONTNEED)`` before each pass), full
  samples read by both, with the bytes the disk read per sample (``/proc/self/io``): a plain map's page fault reads
  the device's read-ahead window around each row (``/sys/block/*/queue/read_ahead_kb``), the cost of caches larger
  than RAM.
"""

from __future__ import annotations

import argparse
import os
import time
from functools import partial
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


def with_reader(ds, reader: str):
    """``ds`` reading its rows with ``NpyRows`` (the loader) or ``MemmapRows`` (the reference)."""
    if reader == "mmap":
        from dexbev.data.cache_rows import NpyRows  # encoded fields have one reader: only .npy rows are compared

        ds._shards = [
            {k: MemmapRows(v) if isinstance(v, NpyRows) else v for k, v in shard.items()} for shard in ds._shards
        ]
    return ds


def cold_rate(make, order: np.ndarray, repeats: int) -> tuple[float, float]:
    """Samples per second and disk bytes read per sample, each pass on a dataset ``make()`` opens afresh over files
    evicted from the page cache (medians). A live map pins its pages, so each pass opens its own."""
    rates, reads = [], []
    for _ in range(repeats):
        ds = make()
        evict(ds)
        before, t = disk_bytes_read(), time.perf_counter()
        for i in order:
            ds[int(i)]
        rates.append(len(order) / (time.perf_counter() - t))
        reads.append((disk_bytes_read() - before) / len(order))
        del ds
    return float(np.median(rates)), float(np.median(reads))


def sample_bytes(ds) -> int:
    return int(sum(v.numel() * v.element_size() for v in ds[0].values()))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--storage", default="outputs/bench_loader")  # its own: 224² views
    args = parser.parse_args(argv)
    storage = Path(args.storage)
    run("sim_lift_panda", storage, OVERRIDES, stages=("raw", "aligned", "cache"), progress=True)
    paths = DatasetPaths(storage, "sim_lift_panda")
    full = BevCacheDataset(paths.cache, views=True)
    rng = np.random.default_rng(0)
    order = rng.permutation(len(full))
    bandwidth = copy_bandwidth(args.repeats * 4)

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    source = paths.work / "sources" / "dexbev" / "sim_lift_panda"
    lerobot = LeRobotDataset("dexbev/sim_lift_panda", root=source, video_backend="pyav")
    lerobot_order = order[: min(len(order), 200)]

    rows = []
    for name, views in (("BEV-only sample", False), ("full sample (BEV + 2 views + vertex maps)", True)):
        for reader in ("NpyRows", "mmap"):
            ds = with_reader(BevCacheDataset(paths.cache, views=views), reader)
            rows.append((name, reader, samples_per_second(ds, order, args.repeats), sample_bytes(ds)))
    lerobot_rate = samples_per_second(lerobot, lerobot_order, max(1, args.repeats // 2))

    print(f"\nLoader throughput, one core, {len(order)} samples, median of {args.repeats} shuffled passes (warm)")
    print(f"np.copyto bandwidth: {bandwidth / 1e9:.2f} GB/s\n")
    mmap_rate = {name: r for name, reader, r, _ in rows if reader == "mmap"}
    table = [
        (
            n,
            reader,
            f"{r:,.0f}",
            f"{b:,}",
            f"{bandwidth / b / r:.2f}",
            f"{r / mmap_rate[n]:.2f}x",
            f"{r / lerobot_rate:.0f}x",
        )
        for n, reader, r, b in rows
    ]
    table.append(
        (
            "lerobot LeRobotDataset.__getitem__, same frames (decoded images)",
            "",
            f"{lerobot_rate:,.0f}",
            "",
            "",
            "",
            "1x",
        )
    )
    _common.print_table(
        ["samples", "reader", "per s", "bytes/sample", "time / copy bound", "vs mmap", "vs lerobot __getitem__"], table
    )

    cold = order[: min(len(order), 64)]
    nbytes = sample_bytes(full)
    del ds, full  # a live map pins its pages in the page cache
    found = {}
    for reader in ("NpyRows", "mmap"):
        found[reader] = cold_rate(
            partial(lambda r: with_reader(BevCacheDataset(paths.cache, views=True), r), reader), cold, args.repeats
        )
    print(f"\nFull samples from a cold page cache, {len(cold)} shuffled, median of {args.repeats} passes")
    print(f"read-ahead: {read_ahead_kb()}\n")
    _common.print_table(
        ["reader", "per s", "disk bytes read / sample", "/ sample's own bytes", "vs mmap"],
        [
            (reader, f"{r:,.0f}", f"{b:,.0f}", f"{b / nbytes:.1f}", f"{r / found['mmap'][0]:.2f}x")
            for reader, (r, b) in found.items()
        ],
    )
    return 0


def read_ahead_kb() -> str:
    found = sorted(Path("/sys/block").glob("*/queue/read_ahead_kb"))
    return ", ".join(f"{p.parts[3]} {p.read_text().strip()} KB" for p in found) or "unknown"


if __name__ == "__main__":
    raise SystemExit(main())
