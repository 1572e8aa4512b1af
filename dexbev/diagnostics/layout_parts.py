"""Where the layout hurts: one checkpoint under each part of the layout alone, at its full range, on tuning seeds.

    python -m dexbev.diagnostics.layout_parts probe_dexbev_drawn \\
        [--checkpoint checkpoints/run9/probe_dexbev_drawn/checkpoint.pt] [--episodes 30] [--workers 2] \\
        [--out outputs/layout_parts]

The experiment's own evaluation (its cells, frames, controller and noise), on ``--episodes`` tuning seeds from
``dexbev.protocol.TUNING`` per robot, under ``official``, ``layout`` and each ``layout.<part>``
(``dexbev.protocol.LAYOUT_PARTS``: the base's translation and rotation, the table's translation, its height alone,
its tilt and its turn). Each condition's episodes are kept under ``--out`` as they finish, so a rerun goes on where
it stopped. It prints one markdown table, the diagnostic ladder's reading per part and robot:
success, the share of episodes whose TCP came within ``--reach`` of the object, the share that lifted it by
``--lift``, and the median closest approach of the failures.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from dexbev.config import load_experiment_config
from dexbev.evaluation.runner import evaluate
from dexbev.io import atomic_path
from dexbev.protocol import LAYOUT_PART_CONDITIONS, OFFICIAL, TUNING
from dexbev.results import format_table, wilson_interval

#: Every condition of the screen, in its table's order.
SCREEN = (OFFICIAL, "layout", *LAYOUT_PART_CONDITIONS)


def screen(experiment: str, checkpoint: str, episodes: int, workers: int, out: Path, conditions=SCREEN) -> list[dict]:
    """Every episode of the screen under ``conditions`` (default: ``official``, ``layout`` and each part), per
    robot of the experiment's cells."""
    overrides = [f"eval.seed={TUNING.start}", f"eval.episodes={episodes}", f"eval.workers={workers}"]
    exp = load_experiment_config(experiment, overrides)
    rows = []
    for condition in conditions:
        done = out / f"{condition}.jsonl"
        if done.is_file():
            rows += [json.loads(line) for line in done.read_text().splitlines() if line]
            continue
        got = evaluate(exp, checkpoint, condition, keep=out / "kept" / condition)
        with atomic_path(done) as tmp:
            tmp.write_text("".join(json.dumps(r) + "\n" for r in got))
        rows += got
    return rows


def ladder(rows: list[dict], reach_m: float, lift_m: float) -> list[tuple]:
    """One row per condition and robot: episodes, success with its Wilson interval, reached, lifted, and the
    failures' median closest approach in cm."""
    cells: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        cells.setdefault((r["condition"], r["robot"]), []).append(r)
    order = list(SCREEN)
    out = []
    for (condition, robot), eps in sorted(cells.items(), key=lambda c: (order.index(c[0][0]), c[0][1])):
        n, k = len(eps), sum(bool(e["success"]) for e in eps)
        lo, hi = wilson_interval(k, n)
        reached = sum(e["min_tcp_object_m"] is not None and e["min_tcp_object_m"] <= reach_m for e in eps)
        lifted = sum(e["max_object_lift_m"] is not None and e["max_object_lift_m"] >= lift_m for e in eps)
        misses = [100 * e["min_tcp_object_m"] for e in eps if not e["success"] and e["min_tcp_object_m"] is not None]
        miss = f"{statistics.median(misses):.1f}" if misses else "–"
        success = f"{k}/{n} = {100 * k / n:.0f}% [{lo:.0f}, {hi:.0f}]"
        out.append((condition, robot, success, f"{100 * reached / n:.0f}%", f"{100 * lifted / n:.0f}%", miss))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("experiment", help="its evaluation settings and cells (conf/experiment/, or the archive)")
    parser.add_argument("--checkpoint", default=None, help="default: checkpoints/<experiment>/checkpoint.pt")
    parser.add_argument("--episodes", type=int, default=30, help="tuning seeds per robot and condition")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reach", type=float, default=0.03, help="metres: the TCP reached the object")
    parser.add_argument("--lift", type=float, default=0.01, help="metres: the object left the table")
    parser.add_argument("--out", type=Path, default=Path("outputs/layout_parts"))
    parser.add_argument("--conditions", default=",".join(SCREEN), help="comma-separated, of " + ", ".join(SCREEN))
    args = parser.parse_args(argv)
    checkpoint = args.checkpoint or f"checkpoints/{args.experiment}/checkpoint.pt"
    if not Path(checkpoint).is_file():
        parser.error(f"{checkpoint}: no such checkpoint")
    out = args.out / args.experiment
    conditions = args.conditions.split(",")
    unknown = [c for c in conditions if c not in SCREEN]
    if unknown:
        parser.error(f"--conditions: {unknown} are not in the screen {list(SCREEN)}")
    rows = screen(args.experiment, checkpoint, args.episodes, args.workers, out, conditions)
    columns = [
        "condition",
        "robot",
        "success",
        f"reached ≤ {100 * args.reach:g} cm",
        f"lifted ≥ {100 * args.lift:g} cm",
    ]
    print(format_table([*columns, "failures' closest approach, cm (median)"], ladder(rows, args.reach, args.lift)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
