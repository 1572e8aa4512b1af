"""Training runs: the learning-rate schedule in closed form, a run that crashes and resumes from its
resume state with the same losses, a run cut off at its stop time and resumed by the same command, and fine-tuning
from a checkpoint that the new one names."""

import hashlib
import json
import math
import time

import pytest
import torch
from omegaconf import OmegaConf

import dexbev.policies.flow.training as train_loop
from dexbev.config import load_experiment_config
from dexbev.data.checks import load_dataset_config
from dexbev.policies.flow.checkpoint import load_policy
from dexbev.policies.flow.training import learning_rate, train
from dexbev.policies.runs import load_resume, resume_key
from tests.conftest import SIM_OVERRIDES


def test_warmup_then_cosine():
    assert learning_rate(0, 100, 1.0, 10) == pytest.approx(0.1)
    assert learning_rate(9, 100, 1.0, 10) == pytest.approx(1.0)
    assert learning_rate(55, 100, 1.0, 10) == pytest.approx(0.5 * (1 + math.cos(math.pi * 0.5)))
    assert learning_rate(100, 100, 1.0, 10) == pytest.approx(0.0, abs=1e-12)


def test_a_crashed_training_run_resumes_from_its_resume_state(sim_storage, tmp_path, monkeypatch):
    storage, _ = sim_storage
    cache = [storage / "cache" / "sim_lift_panda"]
    exp = load_experiment_config(
        "ladder_state", ["train.steps=12", "train.batch_size=8", "train.warmup_steps=2", "+train.checkpoint_every=5"]
    )
    whole = train(exp, cache, tmp_path / "whole", progress=False)

    real_save = train_loop.save_resume

    def save_then_crash(*args, **kwargs):
        real_save(*args, **kwargs)
        if len(args[5]) == 10:
            raise KeyboardInterrupt("killed after the second resume state")

    monkeypatch.setattr(train_loop, "save_resume", save_then_crash)
    with pytest.raises(KeyboardInterrupt):
        train(exp, cache, tmp_path / "crashed", progress=False)
    assert (tmp_path / "crashed" / "resume.pt").exists() and not (tmp_path / "crashed" / "checkpoint.pt").exists()
    monkeypatch.setattr(train_loop, "save_resume", real_save)
    saved = torch.load(tmp_path / "crashed" / "resume.pt", weights_only=True)["seconds"]
    resumed = train(exp, cache, tmp_path / "crashed", progress=False)
    assert resumed["resumed_from"] == 10 and resumed["steps"] == 12 and len(resumed["losses"]) == 12
    assert saved > 0 and resumed["seconds"] > saved  # the CPU budget's clock counts the steps before the crash
    assert resumed["losses"][:10] == pytest.approx(whole["losses"][:10], rel=1e-6)  # the same first 10 steps
    assert not (tmp_path / "crashed" / "resume.pt").exists()  # finished runs leave no resume state
    again = train(exp, cache, tmp_path / "crashed", progress=False)  # finished: not trained again
    assert again["reused"] and again["losses"] == pytest.approx(resumed["losses"])
    _, state = load_policy(resumed["checkpoint"])
    assert state["steps"] == 12 and state["grid"]["resolution"] > 0
    bev = load_dataset_config("sim_lift_panda", SIM_OVERRIDES).bev  # the frame its data is in
    assert state["bev_frame"] == {"frame": bev.frame, "roi": OmegaConf.to_container(bev.roi)}
    # Other settings: the resume state is not used.
    other = load_experiment_config("ladder_state", ["train.steps=12", "train.batch_size=8", "train.lr=1e-4"])
    assert load_resume(tmp_path / "whole" / "missing.pt", "x") is None
    assert resume_key(other, [{"config_hash": "a"}]) != resume_key(exp, [{"config_hash": "a"}])


def test_fine_tuning_starts_from_a_checkpoint_and_names_it(sim_storage, tmp_path):
    storage, _ = sim_storage
    cache = [storage / "cache" / "sim_lift_panda"]
    base = train(
        load_experiment_config("ladder_state", ["train.steps=4", "train.batch_size=8", "train.warmup_steps=1"]),
        cache,
        tmp_path / "base",
        progress=False,
    )
    _, base_state = load_policy(base["checkpoint"])
    exp = load_experiment_config(
        "ladder_state",
        [
            "train.steps=2",
            "train.batch_size=8",
            "train.warmup_steps=1",
            f"+train.init_checkpoint={base['checkpoint']}",
            "train.lr=0",
        ],
    )
    tuned = train(exp, cache, tmp_path / "tuned", progress=False)
    _, state = load_policy(tuned["checkpoint"])
    assert state["init"]["sha256"] == hashlib.sha256(open(base["checkpoint"], "rb").read()).hexdigest()
    assert state["policy"]["action_mean"] == base_state["policy"]["action_mean"]  # its normalisation is kept
    for name, weight in base_state["state_dict"].items():  # lr 0: the weights are the starting ones
        torch.testing.assert_close(state["state_dict"][name], weight)
    wrong = load_experiment_config(
        "demo", ["model=small", f"train.init_checkpoint={base['checkpoint']}", "train.steps=1"]
    )
    with pytest.raises(ValueError, match="model.encoder"):
        train(wrong, cache, tmp_path / "wrong", progress=False)


def test_the_time_budget_counts_cpu_time_not_the_wall_clock(sim_storage, tmp_path, monkeypatch):
    """A machine shared with other work slows a run's wall clock, not its CPU time: 40 one-threaded steps (about
    40 ms of CPU each here) with 0.15 s asleep in each (wall time, no CPU) finish under a 3 s budget, which the wall
    clock would have spent by step 15."""
    storage, _ = sim_storage
    exp = load_experiment_config(
        "ladder_state", ["train.steps=40", "train.batch_size=8", "train.warmup_steps=2", "+train.max_minutes=0.05"]
    )
    real_clip = torch.nn.utils.clip_grad_norm_

    def clip_then_sleep(*args, **kwargs):
        time.sleep(0.15)
        return real_clip(*args, **kwargs)

    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", clip_then_sleep)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the campaign trains (OMP_NUM_THREADS=1): idle OpenMP threads spin on CPU time
    try:
        run = train(exp, [storage / "cache" / "sim_lift_panda"], tmp_path / "budget", progress=False)
    finally:
        torch.set_num_threads(threads)
    assert run["steps"] == 40 and not run["stopped_early"]
    assert run["wall_seconds"] >= 6.0 > 3.0 > run["seconds"] - 1.0  # 1 s for the save after the loop


def test_a_second_training_of_one_folder_says_who_trains_there_and_waits(tmp_path, capsys):
    import subprocess
    import sys
    import time

    from dexbev.policies.runs import one_training_at_a_time

    code = (
        "import sys, time\n"
        "from dexbev.policies.runs import one_training_at_a_time\n"
        "with one_training_at_a_time(sys.argv[1]):\n"
        "    print('holding', flush=True)\n"
        "    time.sleep(2)\n"
    )
    first = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert first.stdout.readline().strip() == "holding"
    start = time.monotonic()
    with one_training_at_a_time(tmp_path):
        waited = time.monotonic() - start  # the first holds it for 2 s after saying so
    assert first.wait() == 0 and waited > 1.0
    assert f"pid {first.pid} is training here; waiting" in capsys.readouterr().err
    with one_training_at_a_time(tmp_path, rank=1), one_training_at_a_time(tmp_path, rank=0):
        pass  # torchrun's ranks train one folder together: one lock each


def test_a_training_stops_at_its_stop_time_and_the_same_command_goes_on(sim_storage, tmp_path, capsys, monkeypatch):
    """`python -m dexbev.train ... --stop-at <time>` (a session's end): past that time the run stops at its next
    resume state and exits 75; the same command without it resumes there and finishes the schedule."""
    from dexbev.policies.runs import CUT_OFF_FILE, STOP_AT_ENV
    from dexbev.train.cli import CUT_OFF_STATUS, main, parse_stop_time

    storage, _ = sim_storage
    out = tmp_path / "run"
    command = [
        "ladder_state",
        *("--caches", str(storage / "cache" / "sim_lift_panda"), "--out", str(out)),
        *("train.steps=12", "train.batch_size=8", "train.warmup_steps=2", "+train.checkpoint_every=5"),
    ]
    monkeypatch.setenv(STOP_AT_ENV, "")  # undone after the test: main sets it for its process
    assert main([*command, "--stop-at", "2000-01-01 00:00"]) == CUT_OFF_STATUS  # long past: the first resume state
    assert "cut off at its stop time (2000-01-01 00:00:00" in capsys.readouterr().err
    assert "after 5 of 12 steps" in (out / CUT_OFF_FILE).read_text()
    assert len(torch.load(out / "resume.pt", weights_only=True)["losses"]) == 5
    assert not (out / "checkpoint.pt").exists()

    monkeypatch.setenv(STOP_AT_ENV, "")  # the next session: no stop time
    assert main(command) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["resumed_from"] == 5 and result["steps"] == 12
    assert not (out / CUT_OFF_FILE).exists() and not (out / "resume.pt").exists()
    # A finished run is reused as it is, whatever the stop time.
    assert main([*command, "--stop-at", "23:59"]) == 0 and '"reused": true' in capsys.readouterr().out
    assert parse_stop_time("10:45") == pytest.approx(
        time.mktime(time.strptime(time.strftime("%Y-%m-%d") + " 10:45", "%Y-%m-%d %H:%M"))
    )
    with pytest.raises(Exception, match="not a date and time"):
        parse_stop_time("at ten")
