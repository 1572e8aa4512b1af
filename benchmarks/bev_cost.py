"""The BEV build, the robot layer's cache build and the deployed policy, this checkout against an older commit.

    .venv/bin/python benchmarks/bev_cost.py [--against 839be3c] [--repeats 3]

Three measurements, each on one pinned core in a process of its own (as a server or a cache worker runs them: what
a process did before changes its allocator's state, and an act() after a cache build measured 20-40% slower), the
two trees in turn ``--repeats`` times (the table gives each tree's median and the ratio):

* the BEV build: ``bev_from_views`` of ``benchmarks/geometry.py``'s three rendered VGA views into 224², the median
  of 100 calls;
* the BEV cache with the robot layer: ``cache.build_shard`` of every episode of a 3-episode ``sim_lift_panda``
  aligned store (the one ``benchmarks/cache.py`` builds; made once, by this checkout, and read by both trees), CPU
  time per sample;
* the committed ``result_dexbev`` through ``dexbev.policies.load(...).act()`` on a live Lift observation (seed 1000,
  ``camera+layout``), CPU ms per chunk, the median of 100 (``benchmarks/training.py``'s deployed path).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from training import HERE, deployed_policy, old_and_new, run_in_tree

EPISODES = 3


def measure(storage: str, what: str) -> dict:
    """One tree's measurement ``what`` (bev, cache or act), run inside that tree: its ``dexbev`` is imported before
    anything of this folder's, whose ``_common`` puts this checkout on the path."""
    import numpy as np
    import torch

    import dexbev

    sys.path.insert(0, str(Path(__file__).parent))
    torch.set_num_threads(1)
    out = {"dexbev": dexbev.__file__}
    if what == "bev":
        import _common
        from geometry import rendered_views

        from dexbev.geometry import BevGrid, bev_from_views

        views, grid = rendered_views(), BevGrid()
        out["bev_build_ms"] = 1e3 * _common.median_seconds(lambda: bev_from_views(views, grid), 100, warmup=3)
    elif what == "cache":
        from dexbev.data import cache
        from dexbev.data.checks import load_dataset_config
        from dexbev.data.store import EpisodeStore

        cfg = load_dataset_config("sim_lift_panda", [f"source.n_episodes={EPISODES}"])
        aligned = EpisodeStore(Path(storage) / "aligned" / "sim_lift_panda")
        spec = cache.cache_spec(cfg, aligned)
        with tempfile.TemporaryDirectory() as shards:
            cache.build_shard(spec, 0, shards)  # compiles the kernels, builds the robot
            start, samples = time.process_time(), 0
            for i in range(len(aligned)):
                samples += cache.build_shard(spec, i, shards)["samples"]
            out["cache_samples_per_s"] = samples / (time.process_time() - start)
    else:
        from dexbev.serve import bev_frame_of
        from dexbev.sim.benchmark import BenchmarkEnv, deploy_observation

        with BenchmarkEnv("lift", "panda") as env:
            obs = env.reset(1000, "camera+layout", render=True)
            ckpt = HERE / "checkpoints" / "result_dexbev" / "checkpoint.pt"
            deployed = deployed_policy(ckpt, env.robot.name, bev_frame_of("sim_lift_panda_100", ckpt))
            raw = deploy_observation(obs, env.robot)
            for _ in range(5):
                deployed.act(raw)
            times = []
            for _ in range(100):
                start = time.process_time()
                deployed.act(raw)
                times.append(1e3 * (time.process_time() - start))
        out["act_ms"] = float(np.median(times))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", default="839be3c", help="the older commit (default: before the rasters' pass)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--measure", nargs=2, metavar=("STORAGE", "WHAT"), help=argparse.SUPPRESS)  # as JSON
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(*args.measure)))
        return 0
    sys.path.insert(0, str(Path(__file__).parent))
    import _common

    from dexbev.pipeline import run

    found: dict[str, list[dict]] = {"old": [], "new": []}
    with tempfile.TemporaryDirectory(prefix="dexbev-bev-cost-bench-") as tmp:
        run("sim_lift_panda", Path(tmp), [f"source.n_episodes={EPISODES}"], stages=("raw", "aligned"), progress=False)
        with old_and_new(args.against, Path(tmp)) as trees:
            for _ in range(args.repeats):
                for name, tree in trees.items():
                    got = {}
                    for what in ("bev", "cache", "act"):
                        out = json.loads(
                            run_in_tree(name, tree, [__file__, "--measure", tmp, what], pin=True)
                            .strip()
                            .splitlines()[-1]
                        )
                        assert out.pop("dexbev").startswith(str(tree)), f"{name}: not the tree's dexbev"
                        got.update(out)
                    found[name].append(got)
    med = {n: {k: statistics.median(r[k] for r in runs) for k in runs[0]} for n, runs in found.items()}
    rows = [
        ("BEV build, 3 VGA views -> 224², ms", "bev_build_ms", False),
        (f"BEV cache with the robot layer, samples/s ({EPISODES} Lift episodes)", "cache_samples_per_s", True),
        ("committed `result_dexbev`, `load().act()`, CPU ms per chunk", "act_ms", False),
    ]
    # This VM's host noise only ever adds time, in bursts: the best run is shown beside the median.
    best = {n: {k: (max if higher else min)(r[k] for r in runs) for _, k, higher in rows} for n, runs in found.items()}
    print(f"\none core, {args.against} against this checkout, median (best) of {args.repeats} runs each\n")
    _common.print_table(
        ["measurement", args.against, "now", "ratio of medians", "of the best", "each run (old; new)"],
        [
            (
                name,
                f"{med['old'][k]:.2f} ({best['old'][k]:.2f})",
                f"{med['new'][k]:.2f} ({best['new'][k]:.2f})",
                f"{(med['new'][k] / med['old'][k]) if higher else (med['old'][k] / med['new'][k]):.2f}x",
                f"{(best['new'][k] / best['old'][k]) if higher else (best['old'][k] / best['new'][k]):.2f}x",
                "; ".join(", ".join(f"{r[k]:.1f}" for r in found[n]) for n in ("old", "new")),
            )
            for name, k, higher in rows
        ],
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
