"""Scripted-expert success rates per robot x task x condition, as a markdown table (and JSON lines).

    python -m dexbev.sim.expert_success                       # every task, robot and condition, 20 seeds
    python -m dexbev.sim.expert_success tasks=[lift] robots=[panda] n_episodes=5
    python -m dexbev.sim.expert_success out=outputs/expert_success.jsonl
    python -m dexbev.sim.expert_success report=[a.jsonl,b.jsonl]    # the table of earlier runs
    python -m dexbev.sim.expert_success ... results=outputs/result/results experiment=suite_expert

``results=`` also writes the episodes into the results store as ``sim_evaluation`` rows of ``experiment`` (one
partition per condition, the columns a policy's evaluation writes), so the expert is a row of the results tables.

Each episode's result (success, steps, timing, and the sampled perturbation) is one JSON line, so the
table can be rebuilt and every episode reproduced from its seed.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf

from dexbev.io import atomic_path
from dexbev.progress import progress_bar
from dexbev.protocol import CONDITIONS, task_names
from dexbev.sim.benchmark import BenchmarkEnv, load_benchmark, rollout
from dexbev.sim.experts import ScriptedExpert
from dexbev.sim.render_mesh import render_meshes_named

DEFAULTS = {
    "tasks": None,  # every task of the benchmark (dexbev.protocol.task_names)
    "robots": None,
    "conditions": list(CONDITIONS),
    "n_episodes": 20,
    "seed": 0,
    "out": "outputs/expert_success.jsonl",
    "report": None,
    "results": None,  # a results folder (<storage>/results): write the episodes as sim_evaluation rows too
    "experiment": "expert",
    "render_meshes": "light",  # light | full: what the cameras draw (the expert reads none; perturbations do)
}


def evaluate(
    tasks, robots, conditions, n_episodes: int, seed: int, out: Path, render_meshes: str = "light"
) -> list[dict]:
    results = []
    meshes = render_meshes_named(render_meshes)
    cells = [(t, r) for t in tasks for r in load_benchmark(t).robots if robots is None or r in robots]
    with atomic_path(out) as tmp, open(tmp, "w") as log:
        for task, robot in cells:
            with BenchmarkEnv(task, robot, render_meshes=meshes) as env:
                expert = ScriptedExpert(task, env.arm_order)
                for condition in conditions:
                    bar = progress_bar(range(seed, seed + n_episodes), desc=f"{task}/{robot}/{condition}", leave=False)
                    for s in bar:
                        result = rollout(expert, task, robot, condition, s, env=env).to_dict()
                        results.append(result)
                        log.write(json.dumps(result) + "\n")
                        log.flush()
    return results


def write_evaluation_rows(results: list[dict], folder: str | Path, experiment: str) -> list[Path]:
    """The episodes as ``sim_evaluation`` rows of ``experiment``, one partition per condition (as the asset writes)."""
    from dexbev.results import write_rows

    skip = {"perturbation"}
    by_condition: dict[str, list[dict]] = {}
    for r in results:
        row = {"experiment": experiment, "dataset": None, **{k: v for k, v in r.items() if k not in skip}}
        by_condition.setdefault(r["condition"], []).append(
            {**row, "checkpoint": "scripted expert", "checkpoint_steps": 0}
        )
    return [
        write_rows(folder, "sim_evaluation", f"{experiment}__{c.replace('+', '_')}", rows)
        for c, rows in by_condition.items()
    ]


def table(results: list[dict]) -> str:
    cells: dict[tuple[str, str], dict[str, list[bool]]] = {}
    conditions = []
    for r in results:
        cells.setdefault((r["task"], r["robot"]), {}).setdefault(r["condition"], []).append(r["success"])
        if r["condition"] not in conditions:
            conditions.append(r["condition"])
    lines = ["| task | robot | " + " | ".join(conditions) + " |", "|---|---|" + "---:|" * len(conditions)]
    for (task, robot), by_condition in cells.items():
        row = []
        for c in conditions:
            s = by_condition.get(c, [])
            row.append(f"{100 * sum(s) / len(s):.0f}% ({sum(s)}/{len(s)})" if s else "")
        lines.append(f"| {task} | {robot} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    cfg = OmegaConf.merge(OmegaConf.create(DEFAULTS), OmegaConf.from_dotlist(sys.argv[1:] if argv is None else argv))
    if cfg.report:
        results = [json.loads(line) for path in cfg.report for line in Path(path).read_text().splitlines() if line]
        print(table(results))
        return 0
    start = time.perf_counter()
    results = evaluate(
        cfg.tasks or task_names(),
        cfg.robots,
        cfg.conditions,
        cfg.n_episodes,
        cfg.seed,
        Path(cfg.out),
        str(cfg.render_meshes),
    )
    steps = sum(r["steps"] for r in results)
    print(table(results))
    if cfg.results:
        written = write_evaluation_rows(results, cfg.results, str(cfg.experiment))
        print(f"sim_evaluation rows of '{cfg.experiment}': {', '.join(str(p) for p in written)}")
    print(f"\n{len(results)} episodes, {steps} env steps in {time.perf_counter() - start:.0f} s; episodes in {cfg.out}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
