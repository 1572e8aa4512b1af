"""Scripted-expert success rates per robot x task x condition, as a markdown table (and JSON lines).

    python -m dexbev.sim.expert_success                       # every task, robot and condition, 20 seeds
    python -m dexbev.sim.expert_success tasks=[lift] robots=[panda] n_episodes=5
    python -m dexbev.sim.expert_success out=outputs/expert_success.jsonl
    python -m dexbev.sim.expert_success report=[a.jsonl,b.jsonl]    # the table of earlier runs

Each episode's result (success, steps, timing, and the sampled perturbation) is one JSON line, so the
table can be rebuilt and every episode reproduced from its seed.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf
from tqdm import tqdm

from dexbev.io import atomic_path
from dexbev.sim.benchmark import BenchmarkEnv, load_benchmark, rollout
from dexbev.sim.experts import ScriptedExpert
from dexbev.sim.perturbation import CONDITIONS

DEFAULTS = {
    "tasks": ["lift", "stack", "two_arm_lift"],
    "robots": None,
    "conditions": list(CONDITIONS),
    "n_episodes": 20,
    "seed": 0,
    "out": "outputs/expert_success.jsonl",
    "report": None,
}


def evaluate(tasks, robots, conditions, n_episodes: int, seed: int, out: Path) -> list[dict]:
    results = []
    cells = [(t, r) for t in tasks for r in load_benchmark(t).robots if robots is None or r in robots]
    with atomic_path(out) as tmp, open(tmp, "w") as log:
        for task, robot in cells:
            with BenchmarkEnv(task, robot) as env:
                expert = ScriptedExpert(task, env.arm_order)
                for condition in conditions:
                    bar = tqdm(range(seed, seed + n_episodes), desc=f"{task}/{robot}/{condition}", leave=False)
                    for s in bar:
                        result = rollout(expert, task, robot, condition, s, env=env).to_dict()
                        results.append(result)
                        log.write(json.dumps(result) + "\n")
                        log.flush()
    return results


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
    results = evaluate(cfg.tasks, cfg.robots, cfg.conditions, cfg.n_episodes, cfg.seed, Path(cfg.out))
    steps = sum(r["steps"] for r in results)
    print(table(results))
    print(f"\n{len(results)} episodes, {steps} env steps in {time.perf_counter() - start:.0f} s; episodes in {cfg.out}")
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
