"""The BEV cache with the robot layer: frames per second on one core, before and after, in one process.

    .venv/bin/python benchmarks/cache.py [--episodes 3] [--repeats 3] [--storage DIR]

The aligned store of ``sim_lift_panda`` (``--episodes`` Lift episodes on the Panda, two 128² RGB-D cameras, the
BEV at 224², 1.5 m) is built once under ``--storage`` (a temporary folder by default) by the real stages. Then
``build_shard`` writes every episode's shard, one process, with the robot's surface as cache format 4 drew it (4 mm
vertex clustering, the reference defined here) and as today's does (quadric decimation, ``dexbev.robots``),
alternating; the median of ``--repeats`` rounds. Then the same shards are written as cache format 5 stored them
(every field ``.npy``) and as format 7 does (``dexbev.data.cache_rows``: zstd rows, vertex maps as depth), and read
back: bytes per sample, and the CPU time to write and to read them. (Format 6 stored the images as PNG:
``benchmarks/training.py`` reads a format 6 cache against a format 7 one through each commit's own loader.)
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path
from unittest import mock

import _common  # first: it sets the thread counts before numpy and torch load
import numpy as np
from omegaconf import OmegaConf

from dexbev import robots
from dexbev.data import cache
from dexbev.data.checks import load_dataset_config
from dexbev.data.store import EpisodeStore


def vertex_clustering(vertices: np.ndarray, faces: np.ndarray, cell: float = 0.004):
    """Cache format 4's surface: vertices in one ``cell``-metre voxel merged into their mean, collapsed and
    repeated faces dropped."""
    _, cluster, counts = np.unique(
        np.floor(vertices / cell).astype(np.int64), axis=0, return_inverse=True, return_counts=True
    )
    cluster = cluster.reshape(-1)
    mean = np.zeros((len(counts), 3))
    np.add.at(mean, cluster, vertices)
    mean /= counts[:, None]
    f = cluster[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return mean, f[np.sort(first)]


def compare_storage(spec, aligned, repeats: int) -> dict:
    """Format 5's storage (every field ``.npy``; vertex maps lifted at build time) against format 7's (encoded rows):
    bytes per sample, and CPU time per sample to write and to read every field back; medians of ``repeats``."""
    from dexbev.data import cache_rows

    layouts = {"format 5: every field .npy": lambda *_: "npy", "format 7: encoded rows": cache_rows.codec_of}
    times = {name: {"write": [], "read": []} for name in layouts}
    out = {}
    with tempfile.TemporaryDirectory() as root:
        for _ in range(repeats):
            for name, codec in layouts.items():
                folder = Path(root) / name.split(":")[0].replace(" ", "_")
                folder.mkdir(exist_ok=True)
                with mock.patch.object(cache, "codec_of", codec):
                    storage = spec.storage()
                    start, samples = time.process_time(), 0
                    for i in range(len(aligned)):
                        samples += cache.build_shard(spec, i, str(folder))["samples"]
                    times[name]["write"].append((time.process_time() - start) / samples)
                start = time.process_time()
                for shard in sorted(folder.glob("episode_*")):
                    readers = [cache_rows.open_field(shard, k, c) for k, c in storage.items()]
                    for row in range(len(readers[0])):
                        for rows in readers:
                            rows[row]
                times[name]["read"].append((time.process_time() - start) / samples)
                files = [p for p in folder.rglob("*") if p.suffix in (".npy", ".rows")]
                out[name] = {"bytes": sum(p.stat().st_size for p in files) / samples}
    for name, t in times.items():
        out[name].update({k: statistics.median(v) for k, v in t.items()})
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--storage", default=None)
    args = parser.parse_args(argv)
    _common.pin_one_core()
    from dexbev.pipeline import run

    storage = Path(args.storage or tempfile.mkdtemp(prefix="dexbev-bench-cache-"))
    overrides = [f"source.n_episodes={args.episodes}"]
    run("sim_lift_panda", storage, overrides, stages=("raw", "aligned"), progress=False)
    cfg = load_dataset_config("sim_lift_panda", overrides)
    aligned = EpisodeStore(storage / "aligned" / "sim_lift_panda")
    spec = cache.cache_spec(cfg, aligned)
    robot_config = OmegaConf.create(spec.robot_config)
    surfaces = {"before: 4 mm vertex clustering (format 4)": robots.robot_from_config(robot_config)}
    with mock.patch.object(robots, "decimate", lambda v, f, target: vertex_clustering(v, f)):
        surfaces[next(iter(surfaces))]._surface_mesh  # noqa: B018  (computed now, with the old simplification)
    surfaces["after: quadric decimation"] = robots.robot_from_config(robot_config)
    faces = {name: len(r._surface_mesh[1]) for name, r in surfaces.items()}
    times: dict[str, list[float]] = {name: [] for name in surfaces}
    samples = 0
    with tempfile.TemporaryDirectory() as out:
        for _ in range(args.repeats):
            for name, robot in surfaces.items():
                with mock.patch.object(cache, "_robot", lambda _config, robot=robot: robot):
                    start, samples = time.process_time(), 0
                    for i in range(len(aligned)):
                        samples += cache.build_shard(spec, i, out)["samples"]
                    times[name].append((time.process_time() - start) / samples)
        shard = Path(out) / "episode_000000"
        n = json.loads((shard / "shard.json").read_text())["samples"]
        fields = {p.name: p.stat().st_size / n for p in shard.iterdir() if p.suffix in (".npy", ".rows")}
    storages = compare_storage(spec, aligned, args.repeats)
    before = statistics.median(times[next(iter(times))])
    print(f"sim_lift_panda, {args.episodes} episodes ({samples} samples), one core, median of {args.repeats}\n")
    rows = [
        (
            name,
            f"{faces[name]:,}",
            f"{1e3 * statistics.median(t):.1f}",
            f"{1 / statistics.median(t):.0f}",
            f"{before / statistics.median(t):.2f}x",
        )
        for name, t in times.items()
    ]
    _common.print_table(["robot surface", "faces", "CPU ms per sample", "samples/s", "vs before"], rows)
    print("\nHow the fields are stored (today's robot surface; writing: build_shard, reading: every field of every")
    print("sample through dexbev.data.cache_rows.open_field, as the loader reads them):\n")
    base = storages[next(iter(storages))]
    _common.print_table(
        ["storage", "KB per sample", "vs format 5", "CPU ms per sample, writing", "CPU ms per sample, reading"],
        [
            (
                name,
                f"{r['bytes'] / 1024:.0f}",
                f"{r['bytes'] / base['bytes']:.1%}",
                f"{1e3 * r['write']:.1f}",
                f"{1e3 * r['read']:.2f}",
            )
            for name, r in storages.items()
        ],
    )
    print(f"\nbytes per sample: {sum(fields.values()) / 1024:.0f} KB")
    big = sorted(fields.items(), key=lambda kv: -kv[1])[:6]
    _common.print_table(["field", "KB per sample"], [(k, f"{v / 1024:.1f}") for k, v in big])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
