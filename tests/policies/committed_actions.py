"""The first control steps of every committed checkpoint in one fixed Lift episode, through the evaluation's own
controller (``job_controller``): the reference that a move of the policy code must not change.

    python -m tests.policies.committed_actions         # rewrites tests/policies/data/committed_actions.json
    python -m tests.policies.committed_actions --add   # adds a newly committed checkpoint, keeps the others

Each checkpoint runs on its experiment's Panda cell (``result_dexbev``'s where its experiment is archived or gone),
seed ``SEED``, condition ``official``, for ``STEPS`` control steps (two replans of a flow policy; one to two
chunks of a LeRobot one), on one thread.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).with_name("data") / "committed_actions.json"
SEED, STEPS = 7, 12


def committed_checkpoints() -> list[Path]:
    folder = ROOT / "checkpoints"
    return sorted(p for p in folder.rglob("*.pt") if p.name != "resume.pt")  # a resume state is no policy yet


def panda_job(path: Path, state: dict):
    """The official Panda Lift job of the checkpoint's experiment (its config's dataset frame and image size)."""
    from dexbev.config import load_experiment_config
    from dexbev.data.checks import load_dataset_config
    from dexbev.evaluation.runner import bev_frame_for, eval_jobs

    try:
        exp = load_experiment_config(str(state["experiment"]))
    except Exception:  # an experiment no config names today: the Lift result's cell
        exp = load_experiment_config("result_dexbev")
    jobs = eval_jobs(exp, str(path), "official", bev_for=lambda d: bev_frame_for(load_dataset_config(d), ROOT / "-"))
    job = next(j for j in jobs if j.task == "lift" and j.robot == "panda")
    return replace(job, seeds=(SEED,))


@functools.cache
def benchmark_env(task: str, robot: str, image_size):
    """One simulator per cell for the whole run: an episode's reset is seeded, so reuse changes nothing."""
    from dexbev.sim.benchmark import BenchmarkEnv

    return BenchmarkEnv(task, robot, image_size=image_size)


def first_actions(path: Path) -> list[list[float]]:
    """The robosuite actions of the first ``STEPS`` control steps of the checkpoint in the fixed episode."""
    import torch

    from dexbev.evaluation.runner import job_controller, read_checkpoint

    torch.set_num_threads(1)
    state = read_checkpoint(path)
    job = panda_job(path, state)
    actions = []
    env = benchmark_env(job.task, job.robot, job.image_size)
    controller = job_controller(job, state, env)
    controller.reset(SEED)
    obs = env.reset(SEED, job.condition, render=controller.needs_images)
    while len(actions) < STEPS:
        for action in np.atleast_2d(controller.act(obs)):
            actions.append([float(a) for a in action])
            obs, _ = env.step(action, render=controller.needs_images)
            if len(actions) == STEPS:
                break
    return actions


def main(argv=None) -> None:
    """Write the reference for every committed checkpoint; with ``--add``, add those the reference lacks (a new
    checkpoint's actions as this commit's code gives them) and keep every other entry as it was."""
    add = "--add" in (sys.argv[1:] if argv is None else argv)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    out = json.loads(REFERENCE.read_text()) if add else {"commit": commit, "seed": SEED, "steps": STEPS, "actions": {}}
    for path in committed_checkpoints():
        name = str(path.relative_to(ROOT))
        if add and name in out["actions"]:
            continue
        out["actions"][name] = first_actions(path)
        out.setdefault("added", {})[name] = commit if add else out["commit"]
        print(name, np.round(out["actions"][name][0], 4).tolist(), file=sys.stderr)
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    REFERENCE.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
