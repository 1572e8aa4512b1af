"""What every benchmark shares: its thread setup, the repository on the path, medians and Markdown tables.

Import it first, before numpy or torch: the thread counts are read when those load.

    import _common  # first: it sets the thread counts before numpy and torch load
    _common.pin_one_core()       # the benchmarks measured "on one core"
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)  # `python benchmarks/x.py` from anywhere imports this checkout's dexbev
os.environ.setdefault("HF_HUB_OFFLINE", "1")

# One thread per library: a benchmark that wants more sets torch's count itself (benchmarks/policy.py).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"


def pin_one_core() -> int:
    """Run this process on the first core it may use (so a measurement is not spread across cores);
    returns that core."""
    core = sorted(os.sched_getaffinity(0))[0] if hasattr(os, "sched_getaffinity") else 0
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {core})
    return core


def median_seconds(fn: Callable[[], object], repeats: int, warmup: int = 1) -> float:
    """The median wall time of ``fn()`` over ``repeats`` calls, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def print_table(header: Sequence[str], rows: Sequence[Sequence[object]], numeric: Sequence[bool] | None = None) -> str:
    """Print (and return) a Markdown table; ``numeric`` columns are right-aligned (default: all but the first)."""
    numeric = list(numeric) if numeric is not None else [False] + [True] * (len(header) - 1)
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" if n else "---" for n in numeric) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    text = "\n".join(lines)
    print(text)
    return text


def lerobot_baseline(kind: str, storage: str):
    """A freshly initialised LeRobot baseline (``act`` or ``diffusion``, conf/model/lerobot_<kind>.yaml) on the
    LeRobot export of ``sim_lift_panda`` with 2 demos (built once under ``storage`` by the real stages), with its
    processors: ``(experiment, dataset metadata, LeRobotDataset with the policy's delta timestamps, config,
    policy, pre-processor, post-processor)``."""
    from lerobot.datasets.factory import resolve_delta_timestamps

    from dexbev.config import load_experiment_config
    from dexbev.data.store import EpisodeStore
    from dexbev.paths import DatasetPaths
    from dexbev.pipeline import run
    from dexbev.policies.lerobot.configuration import baseline_config, make_baseline, make_processors
    from dexbev.policies.lerobot.training import training_dataset

    run("sim_lift_panda", storage, ["source.n_episodes=2"], stages=("raw", "aligned"), progress=False)
    exp = load_experiment_config(f"result_lerobot_{kind}", ["datasets=[sim_lift_panda]"])
    store = EpisodeStore(DatasetPaths(storage, "sim_lift_panda").aligned)
    repo_id, root, meta, dataset_cls = training_dataset(exp, [store], storage)
    config = baseline_config(dict(exp.model), meta.features)
    dataset = dataset_cls(repo_id, root=root, delta_timestamps=resolve_delta_timestamps(config, meta))
    pre, post = make_processors(config, meta.stats)
    return exp, meta, dataset, config, make_baseline(config), pre, post
