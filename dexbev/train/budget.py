"""One training budget for several experiments, fixed as steps from one timing, so every machine runs the same
schedule (issue 38: a time budget that shortens the schedule gives a slower machine a shorter run).

    python -m dexbev.train.budget suite_dexbev suite_ablation_2d ... --passes 10 --reference suite_dexbev
    python -m dexbev.train.budget result_dexbev result_ablation_2d --minutes 60

Each experiment is trained twice for a few steps on its own data (one thread, in a temporary folder, nothing
kept), and the difference of the two runs' CPU seconds over the difference of their steps is its cost per step, so
the fixed cost of a run (opening the caches, building the model) drops out. The budget is CPU minutes of one core,
given (``--minutes``) or the minutes that give ``--reference`` ``--passes`` passes over its training samples; each
experiment's steps are the budget over its cost per step. The table says what to write into each experiment's
``train.steps``.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

#: The two short runs each experiment is timed with: their difference is the cost of the steps alone.
TIMED_STEPS = (10, 40)


def timed_run(exp: DictConfig, datasets, steps: int, out_dir: Path) -> dict:
    """``exp`` trained for ``steps`` steps in ``out_dir`` with no time cap and no resume states; its result."""
    from dexbev.train.experiment import train_experiment

    short = OmegaConf.create(OmegaConf.to_container(exp, resolve=True))
    for key, value in (("steps", steps), ("max_minutes", None), ("checkpoint_every", 0), ("log_images_every", 0)):
        OmegaConf.update(short, f"train.{key}", value, force_add=True)
    return train_experiment(short, datasets, out_dir, progress=False)


def cost_per_step(exp: DictConfig, datasets, steps: tuple[int, int] = TIMED_STEPS) -> dict:
    """``{seconds_per_step, batch_size, samples}`` of ``exp`` from two short runs of ``steps`` (CPU seconds)."""
    few, more = steps
    if not 0 < few < more:
        raise ValueError(f"timed steps must be 0 < few < more, got {steps}")
    with tempfile.TemporaryDirectory(prefix=f"budget-{exp.name}-") as tmp:
        a = timed_run(exp, datasets, few, Path(tmp) / "few")
        gc.collect()  # the first run's datasets and their open files go before the next opens its own
        b = timed_run(exp, datasets, more, Path(tmp) / "more")
        gc.collect()
    per_step = (float(b["seconds"]) - float(a["seconds"])) / (more - few)
    if not per_step > 0:
        raise RuntimeError(f"{exp.name}: {more} steps took no longer than {few}; time it on an idle core")
    return {"seconds_per_step": per_step, "batch_size": int(exp.train.batch_size), "samples": int(b["samples"])}


def median_cost(timings: list[dict]) -> dict:
    """One experiment's repeated ``cost_per_step``: the median cost per step, with every timing's in ``timings``."""
    per_step = sorted(t["seconds_per_step"] for t in timings)
    return {**timings[0], "seconds_per_step": float(np.median(per_step)), "timings": per_step}


def budget_minutes(cost: dict, passes: float) -> float:
    """The CPU minutes that give a run of ``cost`` (``cost_per_step``) ``passes`` passes over its samples."""
    steps = math.ceil(passes * cost["samples"] / cost["batch_size"])
    return steps * cost["seconds_per_step"] / 60.0


def budget_rows(costs: dict[str, dict], minutes: float) -> list[dict]:
    """Per experiment: the steps ``minutes`` of CPU buy at its cost per step, and the passes they make."""
    rows = []
    for name, cost in costs.items():
        steps = int(60.0 * minutes / cost["seconds_per_step"] + 1e-6)  # the reference's own steps, not one short
        rows.append(
            {
                "experiment": name,
                **cost,
                "samples_per_second": cost["batch_size"] / cost["seconds_per_step"],
                "steps": steps,
                "passes": steps * cost["batch_size"] / cost["samples"],
            }
        )
    return rows


def markdown(rows: list[dict], minutes: float) -> str:
    from dexbev.results import format_table

    columns = ["experiment", "batch", "s per step", "timings", "samples/s", "training samples", "steps", "passes"]
    cells = [
        (f"`{r['experiment']}`", r["batch_size"], f"{r['seconds_per_step']:.3f}")
        + (" ".join(f"{t:.3f}" for t in r.get("timings", [r["seconds_per_step"]])), f"{r['samples_per_second']:.1f}")
        + (f"{r['samples']:,}", f"{r['steps']:,}", f"{r['passes']:.1f}")
        for r in rows
    ]
    return f"Budget: {minutes:.1f} CPU-min of one core per experiment.\n\n" + format_table(columns, cells)


def main(argv=None) -> int:
    from dexbev.config import load_experiment_config
    from dexbev.data.checks import load_dataset_config
    from dexbev.data.stages import dataset_paths
    from dexbev.paths import default_storage

    parser = argparse.ArgumentParser(prog="python -m dexbev.train.budget", description=__doc__.split("\n\n")[0])
    parser.add_argument("experiments", nargs="+")
    how = parser.add_mutually_exclusive_group(required=True)
    how.add_argument("--minutes", type=float, help="the budget: CPU minutes of one core per experiment")
    how.add_argument("--passes", type=float, help="the budget that gives --reference this many passes")
    parser.add_argument("--reference", help="the experiment --passes is for (default: the first)")
    parser.add_argument("--steps", default=",".join(map(str, TIMED_STEPS)), help="the two timed runs' steps")
    parser.add_argument("--repeats", type=int, default=1, help="timings per experiment, in turn; the median is kept")
    args = parser.parse_args(argv)
    os.environ.setdefault("WANDB_MODE", "disabled")
    import torch

    torch.set_num_threads(1)  # the queue trains each model on one thread
    reference = args.reference or args.experiments[0]
    if args.passes is not None and reference not in args.experiments:  # before minutes of timing, not after
        parser.error(f"--reference {reference} is not one of the experiments timed")
    storage = default_storage()
    steps = tuple(int(s) for s in args.steps.split(","))
    timings: dict[str, list[dict]] = {name: [] for name in args.experiments}
    for _ in range(args.repeats):  # in turn, so a change in the machine's load falls on every experiment alike
        for name in args.experiments:
            exp = load_experiment_config(name)
            datasets = [dataset_paths(storage, load_dataset_config(d)) for d in exp.datasets]
            timings[name].append(cost_per_step(exp, datasets, steps))
            print(f"{name}: {timings[name][-1]['seconds_per_step']:.3f} CPU-s per step", file=sys.stderr)
    costs = {name: median_cost(runs) for name, runs in timings.items()}
    minutes = args.minutes if args.minutes is not None else budget_minutes(costs[reference], args.passes)
    print(markdown(budget_rows(costs, minutes), minutes))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
