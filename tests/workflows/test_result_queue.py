"""The result campaign's queue (`scripts/result_runs.sh`) on a fresh machine, as its plan (`PLAN=1`) reports it: what an
earlier machine committed is restored into the storage first (a finished training, a training cut off with its
resume state), and the plan says what is left to train, from which step, and which data that needs."""

import json
import os
import subprocess
from pathlib import Path

import torch

from dexbev.config import load_experiment_config

ROOT = Path(__file__).resolve().parents[2]


def _plan(storage: Path, record: Path, tmp: Path, *experiments: str) -> str:
    env = dict(os.environ, PLAN="1", RECORD=str(record), DAGSTER_HOME=str(tmp / "dagster_home"))
    env.pop("DEXBEV_STORAGE", None)
    cmd = ["bash", "scripts/result_runs.sh", str(storage), *experiments]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def _resume_state(path: Path, steps: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"key": "a run's key", "losses": torch.ones(steps, dtype=torch.float64)}, path)


def test_a_fresh_machine_restores_what_was_committed_and_plans_the_rest(tmp_path):
    storage, record = tmp_path / "storage", tmp_path / "checkpoints"
    _resume_state(record / "suite_dexbev" / "resume.pt", 42)  # cut off at a session's end after 42 steps
    finished = record / "suite_state"  # trained on another machine: its checkpoint and record
    finished.mkdir(parents=True)
    (finished / "checkpoint.pt").write_bytes(b"weights")
    (finished / "result.json").write_text(json.dumps({"steps": 6000}))

    out = _plan(storage, record, tmp_path, "suite_dexbev", "suite_state")

    steps = load_experiment_config("suite_dexbev").train.steps
    assert f"suite_dexbev: to train ({steps} steps, 42 done: it resumes)" in out, out
    assert "suite_state: trained" in out, out
    assert (storage / "training" / "suite_dexbev" / "resume.pt").read_bytes() == (
        record / "suite_dexbev" / "resume.pt"
    ).read_bytes()
    assert (storage / "training" / "suite_state" / "checkpoint.pt").read_bytes() == b"weights"
    # Only what the untrained row reads is to be built: the suite's six datasets, none of them yet.
    wanted = sorted(load_experiment_config("suite_dexbev").datasets)
    planned = sorted(line.split()[1].rstrip(":") for line in out.splitlines() if line.startswith("dataset "))
    assert planned == wanted, out
    assert all("to build (raw, aligned, cache)" in line for line in out.splitlines() if line.startswith("dataset "))


def test_a_resume_state_that_does_not_load_is_named_in_the_plan(tmp_path):
    storage, record = tmp_path / "storage", tmp_path / "checkpoints"
    (storage / "training" / "suite_dexbev").mkdir(parents=True)
    (storage / "training" / "suite_dexbev" / "resume.pt").write_bytes(b"cut short by a crash")

    out = _plan(storage, record, tmp_path, "suite_dexbev")

    assert "suite_dexbev: to train" in out and "its resume state does not load" in out, out


def test_the_plan_names_each_schedule_and_a_restore_needs_no_data(tmp_path):
    """A CPU-time budget is planned as its minutes, not as the 100,000 steps it never reaches; an experiment that
    evaluates a committed run (``restore_from``) trains nothing and so builds none of its datasets."""
    storage, record = tmp_path / "storage", tmp_path / "checkpoints"

    out = _plan(storage, record, tmp_path, "screen_lerobot_act_today", "screen_lerobot_act_cpu")

    budget = load_experiment_config("screen_lerobot_act_cpu").train.max_minutes
    assert f"screen_lerobot_act_cpu: to train ({budget:g} CPU-min)" in out, out
    source = load_experiment_config("screen_lerobot_act_today").restore_from
    assert f"screen_lerobot_act_today: to restore (from {source})" in out, out
    # Every cell is pending on a fresh machine, so its plan lists the six conditions of a probe.
    assert out.count("to evaluate: official camera layout camera+layout mount camera+layout+mount") == 2, out
    planned = sorted(line.split()[1].rstrip(":") for line in out.splitlines() if line.startswith("dataset "))
    assert planned == sorted(load_experiment_config("screen_lerobot_act_cpu").datasets), out
    alone = _plan(storage, record, tmp_path, "screen_lerobot_act_today")
    assert "to restore" in alone and not [line for line in alone.splitlines() if line.startswith("dataset ")], alone
