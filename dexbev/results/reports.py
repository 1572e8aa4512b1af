"""The paper's tables from the results file: Tab. 1 (official, cross-embodiment), Tab. 2 (mutated camera and
layout), Tab. 3 (real robot), and three plots, as Markdown and PNG files in one folder.

    python -m dexbev.results.reports outputs/store/results/results.duckdb --out outputs/store/reports \\
        [--losses outputs/store/training]        # a folder of <experiment>/losses.json for the loss overlay

The `reports` asset writes the same files under `<storage>/reports/` after every `results_db` refresh.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from dexbev.io import atomic_path
from dexbev.protocol import CONDITIONS, HEADLINE_CONDITIONS, TUNING

FILES = {
    "tab1": "tab1_official.md",
    "tab2": "tab2_mutated.md",
    "tab3": "tab3_real_robot.md",
    "success_by_condition": "success_by_condition.png",
    "success_by_task_robot": "success_by_task_robot.png",
    "training_loss": "training_loss.png",
    "index": "README.md",
}


@dataclass
class Reports:
    """The files written (name -> path) and the numbers behind them, for metadata that the UI plots."""

    files: dict[str, Path] = field(default_factory=dict)
    #: (experiment, condition) -> success % averaged over that experiment's task x robot cells
    mean_success: dict[tuple[str, str], float] = field(default_factory=dict)
    final_loss: dict[str, float] = field(default_factory=dict)


def _sim_cells(db_file) -> list[dict]:
    """``sim_success``'s cells less those evaluated on the tuning seeds (``dexbev.protocol.TUNING``): a screen's
    cells choose settings, they report nothing, so the tables and plots leave them out."""
    from dexbev.results import has_view, query

    if not has_view(db_file, "sim_success"):
        return []
    sql = "SELECT * FROM sim_success s"
    if "seed" in query(db_file, "SELECT * FROM sim_evaluation LIMIT 0")[0]:
        sql += (
            " WHERE NOT EXISTS (SELECT 1 FROM sim_evaluation e WHERE e.experiment = s.experiment"
            " AND e.task IS NOT DISTINCT FROM s.task AND e.robot IS NOT DISTINCT FROM s.robot"
            f" AND e.condition = s.condition AND e.seed BETWEEN {TUNING.start} AND {TUNING.stop - 1})"
        )
    cols, rows = query(db_file, sql)
    return [dict(zip(cols, r)) for r in rows]


def _conditions(cells) -> list[str]:
    found = {c["condition"] for c in cells}
    return [c for c in CONDITIONS if c in found] + sorted(found - set(CONDITIONS))  # unknown ones last


def _pct(successes: int, n: int) -> str:
    from dexbev.results import wilson_interval

    lo, hi = wilson_interval(successes, n)
    return f"{100 * successes / n:.1f} [{lo:.1f}, {hi:.1f}]"


def _table(header: list[str], rows: list[list], align_first: int = 1) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * align_first + "---:|" * (len(header) - align_first)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def tab1_official(cells: list[dict]) -> str:
    """Per experiment, `official` success per task x robot (% [Wilson 95%]) and their mean; cross-embodiment is
    one checkpoint evaluated on more than one robot."""
    official = [c for c in cells if c["condition"] == "official"]
    columns = sorted({(c["task"], c["robot"]) for c in official})
    rows = []
    for exp in sorted({c["experiment"] for c in official}):
        mine = {(c["task"], c["robot"]): c for c in official if c["experiment"] == exp}
        values = [
            _pct(mine[k]["successes"], mine[k]["episodes"]) + f" ({mine[k]['episodes']})" if k in mine else "–"
            for k in columns
        ]
        mean = sum(c["success_pct"] for c in mine.values()) / len(mine)
        robots = {r for _, r in mine}
        rows.append([exp, "yes" if len(robots) > 1 else "no", *values, f"**{mean:.1f}**"])
    header = ["method", "cross-embodiment", *(f"{t or '–'} / {r}" for t, r in columns), "average"]
    return (
        "# Tab. 1: official setup and cross-embodiment\n\n"
        "Success % [Wilson 95%] (episodes) per task / robot under the `official` condition, and the mean over the "
        "cells. *Cross-embodiment*: one checkpoint evaluated on more than one robot.\n\n"
        + (_table(header, rows) if rows else "No `official` evaluation in the results file yet.")
        + "\n"
    )


def tab2_mutated(cells: list[dict]) -> str:
    """Per experiment x condition, success per task pooled over robots (% [Wilson 95%]) and the mean over tasks;
    `official` is the reference row of each experiment."""
    tasks = sorted({c["task"] for c in cells})
    rows = []
    for exp in sorted({c["experiment"] for c in cells}):
        for condition in _conditions([c for c in cells if c["experiment"] == exp]):
            mine = [c for c in cells if c["experiment"] == exp and c["condition"] == condition]
            values, means = [], []
            for task in tasks:
                pooled = [c for c in mine if c["task"] == task]
                if not pooled:
                    values.append("–")
                    continue
                k, n = sum(c["successes"] for c in pooled), sum(c["episodes"] for c in pooled)
                values.append(_pct(k, n))
                means.append(100 * k / n)
            rows.append([exp, f"`{condition}`", *values, f"**{sum(means) / len(means):.1f}**"])
    header = ["method", "condition", *(t or "–" for t in tasks), "average"]
    return (
        "# Tab. 2: mutated camera and scene layout\n\n"
        "Success % [Wilson 95%] per task (both robots pooled) under each condition, and the mean over tasks. "
        "`camera` moves the third-person camera, `layout` the robot and scene base poses, `mount` the wrist "
        "camera's mount (docs/benchmark.md).\n\n" + (_table(header, rows, 2) if rows else "No evaluation yet.") + "\n"
    )


def tab3_real_robot(db_file) -> str:
    """Real-robot success per task (platform) x method, from ``real_robot_summary``; published figures are marked."""
    from dexbev.results import has_view, query

    cols, rows = query(db_file, "FROM real_robot_summary") if has_view(db_file, "real_robot_summary") else ([], [])
    cells = [dict(zip(cols, r)) for r in rows]
    parts = ["# Tab. 3: real-robot trials\n"]
    if not cells:
        return parts[0] + "\nNo trial logs yet (`<storage>/trials/`, format in docs/results/real-robot-trials.md).\n"
    references = sorted({c["reference"] for c in cells if c["source"] == "published" and c["reference"]})
    parts.append(
        "Successes / trials (%) [Wilson 95%] per task and platform. "
        + (
            "Rows marked **published** are figures copied from a paper, not trials run here: "
            + "; ".join(references)
            + ".\n"
            if references
            else "Every row is a trial logged here.\n"
        )
    )
    for task, platform in sorted({(c["task"], c["platform"]) for c in cells}):
        mine = [c for c in cells if c["task"] == task and c["platform"] == platform]
        best = max(c["success_pct"] for c in mine)
        body = []
        for c in mine:
            text = f"{c['successes']}/{c['trials']} ({c['success_pct']:.1f}%)"
            text += f" [{c['wilson_lo_pct']}, {c['wilson_hi_pct']}]"
            body.append([c["method"], f"**{text}**" if c["success_pct"] == best else text, c["source"]])
        parts.append(f"\n## `{task}` on `{platform}`\n\n" + _table(["method", "success", "source"], body))
    return "\n".join(parts) + "\n"


def mean_success(cells: list[dict]) -> dict[tuple[str, str], float]:
    out: dict[tuple[str, str], list[float]] = {}
    for c in cells:
        out.setdefault((c["experiment"], c["condition"]), []).append(c["success_pct"])
    return {k: sum(v) / len(v) for k, v in sorted(out.items())}


def plot_success_by_condition(cells: list[dict], path: Path) -> None:
    import matplotlib.pyplot as plt

    conditions = _conditions(cells)
    means = mean_success(cells)
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(conditions)), 4.0), dpi=110)
    for exp in sorted({e for e, _ in means}):
        xs = [i for i, c in enumerate(conditions) if (exp, c) in means]
        ax.plot(xs, [means[(exp, conditions[i])] for i in xs], marker="o", label=exp)
    ax.set_xticks(range(len(conditions)), conditions, rotation=20, ha="right")
    ax.set_ylim(0, 100)
    ax.set_ylabel("success % (mean over task x robot cells)")
    ax.set_title("Success vs condition")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    _save(fig, path)


def plot_success_by_task_robot(cells: list[dict], path: Path) -> None:
    import matplotlib.pyplot as plt
    import numpy as np

    conditions = [c for c in HEADLINE_CONDITIONS if c in _conditions(cells)]
    conditions = conditions or _conditions(cells)[:1]
    keys = sorted({(c["task"], c["robot"]) for c in cells})
    exps = sorted({c["experiment"] for c in cells})
    got = {(c["experiment"], c["task"], c["robot"], c["condition"]): c["success_pct"] for c in cells}
    fig, axes = plt.subplots(len(conditions), 1, figsize=(max(6.0, 1.2 * len(keys) + 2), 2.6 * len(conditions)))
    axes = np.atleast_1d(axes)
    width = 0.8 / max(1, len(exps))
    for ax, condition in zip(axes, conditions):
        for j, exp in enumerate(exps):
            ys = [got.get((exp, t, r, condition), np.nan) for t, r in keys]
            ax.bar(np.arange(len(keys)) + (j - (len(exps) - 1) / 2) * width, ys, width, label=exp)
        ax.set_xticks(range(len(keys)), [f"{t or '–'}\n{r}" for t, r in keys], fontsize=8)
        ax.set_ylim(0, 100)
        ax.set_ylabel("success %")
        ax.set_title(condition, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=min(4, len(exps)), loc="upper right")
    _save(fig, path)


def plot_training_loss(losses: dict[str, list[float]], path: Path, per_step: dict[str, int] | None = None) -> None:
    """Each run's loss against the training samples it had seen (``per_step``: samples per step, where every run's
    is known), so rows with different batches compare at equal data; against the step otherwise."""
    import matplotlib.pyplot as plt
    import numpy as np

    per_step = per_step or {}
    by_samples = bool(losses) and all(name in per_step for name in losses)
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=110)
    for i, (name, values) in enumerate(sorted(losses.items())):
        y = np.asarray(values, dtype=float)
        window = max(1, len(y) // 50)  # a running mean: per-step losses are noisy
        smooth = np.convolve(y, np.ones(window) / window, mode="valid") if len(y) >= window else y
        x = np.arange(len(smooth)) + window
        if by_samples:
            x = x * per_step[name]
        label = f"{name} ({len(y)} steps" + (f" x {per_step[name]})" if by_samples else ")")
        style = ("-", "--", ":")[i // 10 % 3]  # the colours repeat after ten runs; the line style tells them apart
        ax.plot(x, smooth, label=label, linewidth=1.2, linestyle=style)
    if losses:
        ax.set_yscale("log")
    if by_samples:
        ax.set_xscale("log")
    ax.set_xlabel("training samples seen" if by_samples else "training step")
    ax.set_ylabel("loss (running mean; each model's own loss)")
    ax.set_title("Training loss" if losses else "Training loss: no training run in the results yet")
    ax.grid(alpha=0.3, which="both")
    if losses:
        ax.legend(fontsize=7)
    _save(fig, path)


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def final_losses(db_file, losses: dict[str, list[float]]) -> dict[str, float]:
    """Each experiment's final loss as its training recorded it (the ``training`` table), else its last loss."""
    from dexbev.results import has_view, query

    recorded = (
        dict(query(db_file, "SELECT experiment, final_loss FROM training")[1]) if has_view(db_file, "training") else {}
    )
    return {**{k: v[-1] for k, v in losses.items() if v}, **{k: float(v) for k, v in recorded.items() if v is not None}}


def read_losses(folder: str | Path, experiments: list[str]) -> dict[str, list[float]]:
    """``<folder>/<experiment>/losses.json`` for each experiment that has one."""
    out = {}
    for exp in experiments:
        path = Path(folder) / exp / "losses.json"
        if path.is_file():
            out[exp] = [float(v) for v in json.loads(path.read_text())]
    return out


def read_samples_per_step(folder: str | Path, experiments: list[str]) -> dict[str, int]:
    """Training samples per step of each experiment with a ``<folder>/<experiment>/result.json``: as the run recorded
    it, else its experiment config's batch (times the processes of a data-parallel run)."""
    from dexbev.config import load_experiment_config

    out = {}
    for exp in experiments:
        path = Path(folder) / exp / "result.json"
        if not path.is_file():
            continue
        result = json.loads(path.read_text())
        if "samples_per_step" in result:
            out[exp] = int(result["samples_per_step"])
            continue
        try:
            batch = int(load_experiment_config(exp).train.batch_size)
        except ValueError:  # an experiment no config names any more: the curves stay on steps
            continue
        out[exp] = batch * int(result.get("world_size", 1))
    return out


def write_reports(
    db_file: str | Path,
    out_dir: str | Path,
    losses: dict[str, list[float]] | None = None,
    per_step: dict[str, int] | None = None,
) -> Reports:
    """Write Tab. 1/2/3, the three plots and an index to ``out_dir`` (each file atomically); ``per_step`` puts the
    loss curves on training samples (``read_samples_per_step``)."""
    import matplotlib

    matplotlib.use("Agg")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cells = _sim_cells(db_file)
    losses = losses or {}
    report = Reports(mean_success=mean_success(cells), final_loss=final_losses(db_file, losses))
    texts = {"tab1": tab1_official(cells), "tab2": tab2_mutated(cells), "tab3": tab3_real_robot(db_file)}
    for key, text in texts.items():
        report.files[key] = _write_text(out_dir / FILES[key], text)
    plots = {
        "success_by_condition": lambda p: plot_success_by_condition(cells, p),
        "success_by_task_robot": lambda p: plot_success_by_task_robot(cells, p),
        "training_loss": lambda p: plot_training_loss(losses, p, per_step),
    }
    for key, plot in plots.items():
        if key != "training_loss" and not cells:
            continue
        plot(out_dir / FILES[key])
        report.files[key] = out_dir / FILES[key]
    index = ["# Reports", "", f"Generated from `{db_file}`; cells evaluated on the tuning seeds are left out.", ""]
    index += [f"- [{p.name}]({p.name})" for k, p in report.files.items()]
    index += ["", *(f"![{k}]({p.name})" for k, p in report.files.items() if p.suffix == ".png")]
    report.files["index"] = _write_text(out_dir / FILES["index"], "\n".join(index) + "\n")
    return report


def _write_text(path: Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    return path


def main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m dexbev.results.reports", description="Write Tab. 1/2/3 and the plots of a results file."
    )
    parser.add_argument("db_file", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="the folder to write (created)")
    parser.add_argument("--losses", type=Path, default=None, help="a folder of <experiment>/losses.json")
    args = parser.parse_args(argv)
    if not args.db_file.is_file():
        parser.error(f"{args.db_file}: no such results file (materialise results_db first)")
    experiments = sorted({c["experiment"] for c in _sim_cells(args.db_file)})
    losses = read_losses(args.losses, experiments) if args.losses else {}
    per_step = read_samples_per_step(args.losses, experiments) if args.losses else {}
    report = write_reports(args.db_file, args.out, losses, per_step)
    for path in report.files.values():
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
