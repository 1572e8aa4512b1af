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


QUEUE_EXPERIMENT = """# @package _global_
defaults:
  - /model@model: state
  - /train@train: state
  - _self_
name: queue_state
datasets: [queue_lift]
automation: on_demand
train: {steps: 12, batch_size: 8, warmup_steps: 2, checkpoint_every: 5}
eval:
  task: lift
  episodes: 1
  seed: 1000
  replan_steps: 8
  noise_scale: 1.0
  workers: 1
  control: {rate: 0.1, lag_m: 0.01, grip_margin: 0.1}
  robots:
    panda: queue_lift
"""


def _queue(tmp: Path, record: Path, **env: str) -> str:
    env = dict(
        os.environ,
        COMMIT="1",
        JOBS="1",
        CELLS="official",
        RECORD=str(record),
        DAGSTER_HOME=str(tmp / "dagster_home"),
        DEXBEV_CONF_DIR=str(tmp / "conf"),
        **env,
    )
    env.pop("DEXBEV_STORAGE", None)
    cmd = ["bash", "scripts/result_runs.sh", str(tmp / "storage"), "queue_state"]
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout + done.stderr


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout


def _queue_repo(tmp_path: Path) -> Path:
    """A config tree with `queue_state` (2 Lift demos, 12 steps of the state policy) and a git repository whose
    `checkpoints/` is the queue's RECORD; the record's path."""
    import shutil

    shutil.copytree(ROOT / "conf", tmp_path / "conf")
    lift = (tmp_path / "conf" / "dataset" / "sim_lift_panda.yaml").read_text()
    lift = lift.replace("name: sim_lift_panda", "name: queue_lift").replace("n_episodes: 3", "n_episodes: 2")
    (tmp_path / "conf" / "dataset" / "queue_lift.yaml").write_text(lift)
    (tmp_path / "conf" / "experiment" / "queue_state.yaml").write_text(QUEUE_EXPERIMENT)
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    _git(repo, "config", "user.email", "queue@example.org")
    _git(repo, "config", "user.name", "queue")
    _git(repo, "commit", "-q", "--allow-empty", "-m", "start")
    return repo / "checkpoints"


def test_a_training_cut_off_at_the_sessions_end_is_committed_and_the_next_run_finishes_it(tmp_path):
    """A training past its stop time (the session's end) stops at a resume state: the queue publishes and commits
    it, with the part it trained in `command.txt`; the next run resumes it, and publishing the finished checkpoint
    commits the resume state's deletion and names both parts."""
    record = _queue_repo(tmp_path)
    repo = record.parent
    out = _queue(tmp_path, record, DEXBEV_TRAIN_STOP_AT="946684800")  # 2000-01-01: past, at its first resume state
    assert "queue_state: cut off at STOP_AT after 5 steps" in out, out
    assert "its resume state after 5 steps, cut off" in _git(repo, "log", "-1", "--format=%s")
    assert _git(repo, "ls-files", "checkpoints").split() == [
        "checkpoints/queue_state/command.txt",
        "checkpoints/queue_state/resume.pt",
    ]
    command = (record / "queue_state" / "command.txt").read_text()
    assert command.startswith(
        "JOBS=1 scripts/result_runs.sh ../storage queue_state    # steps 0-5 at"
    )  # as the repo sees it
    assert command.rstrip().endswith(", cut off at STOP_AT"), command
    assert not (tmp_path / "storage" / "results" / "sim_evaluation" / "queue_state__official.parquet").exists()

    out = _queue(tmp_path, record)
    assert "queue_state: to train (12 steps, 5 done: it resumes)" in out, out
    result = json.loads((record / "queue_state" / "result.json").read_text())
    assert result["resumed_from"] == 5 and result["steps"] == 12
    tracked = _git(repo, "ls-files", "checkpoints").split()
    assert "checkpoints/queue_state/resume.pt" not in tracked and not (record / "queue_state" / "resume.pt").exists()
    assert "checkpoints/queue_state/checkpoint.pt" in tracked
    assert "checkpoints/queue_state/sim_evaluation/queue_state__official.parquet" in tracked  # its cell, evaluated
    command = (record / "queue_state" / "command.txt").read_text()
    assert "# steps 5-12 at commit" in command and ", resumed from steps 0-5 at commit" in command, command
    assert "cut off" not in command


def test_a_resume_state_over_the_checkpoint_limit_stays_out_of_git(tmp_path):
    """A cut-off training whose resume state is over CHECKPOINT_LIMIT (LeRobot's, ~200 MB, over what a git host
    takes in one file) is neither copied nor committed: the queue says so, and the state stays in the storage, where
    a rerun on the same machine resumes it."""
    record = _queue_repo(tmp_path)
    state = tmp_path / "storage" / "training" / "queue_state" / "resume.pt"
    out = _queue(tmp_path, record, DEXBEV_TRAIN_STOP_AT="946684800", CHECKPOINT_LIMIT="1000")
    assert "queue_state: cut off at STOP_AT after 5 steps; its resume state is over 1000 bytes: not published" in out
    assert state.is_file() and state.stat().st_size > 1000
    assert not (record / "queue_state").exists()
    assert _git(record.parent, "ls-files").split() == []
