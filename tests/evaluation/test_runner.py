"""An evaluation interrupted by a crash or a session's end resumes: each finished episode is kept until the rows are
written, and a rerun runs only the episodes not yet done (the committed result_ablation_2d checkpoint, Lift, Panda)."""

import shutil
from pathlib import Path

import pytest

import dexbev.evaluation.runner as runner
from dexbev.config import load_experiment_config

CHECKPOINT = Path(__file__).parents[2] / "checkpoints" / "result_ablation_2d" / "checkpoint.pt"
TWO_EPISODES = ["eval.episodes=2", "eval.workers=1", "~eval.robots", "+eval.robots={panda: sim_lift_panda_100}"]
REAL_ROLLOUT = runner.rollout


def recorded_rollout(ran: list, stop_after: int | None = None):
    """``runner.rollout`` that records each seed it runs in ``ran``; with ``stop_after``, the session ends (a
    KeyboardInterrupt) at the start of the episode after that many have run."""

    def rollout(controller, task, robot, condition, seed, env):
        if stop_after is not None and len(ran) >= stop_after:
            raise KeyboardInterrupt
        ran.append(seed)
        return REAL_ROLLOUT(controller, task, robot, condition, seed, env=env)

    return rollout


def test_a_rerun_after_a_crash_runs_only_the_episodes_not_yet_done(tmp_path, monkeypatch):
    exp = load_experiment_config("result_ablation_2d", TWO_EPISODES)
    checkpoint = tmp_path / "checkpoint.pt"
    shutil.copy(CHECKPOINT, checkpoint)
    keep = tmp_path / ".result_ablation_2d__official.episodes"
    ran = []
    monkeypatch.setattr(runner, "rollout", recorded_rollout(ran, stop_after=1))  # the session ends in the second
    with pytest.raises(KeyboardInterrupt):
        runner.evaluate(exp, str(checkpoint), "official", progress=False, keep=keep)
    jobs = runner.eval_jobs(exp, str(checkpoint), "official")
    kept = runner.kept_episodes(keep, jobs)
    assert len(kept) == 1 and ran == [1000]
    first = kept.get("lift-panda-0001000")
    assert first["seed"] == 1000 and first["condition"] == "official"
    monkeypatch.setattr(runner, "rollout", recorded_rollout(ran))
    rows = runner.evaluate(exp, str(checkpoint), "official", progress=False, keep=keep)
    assert ran == [1000, 1001]  # the rerun ran the second seed only
    assert [r["seed"] for r in rows] == [1000, 1001]
    assert {k: rows[0][k] for k in first} == first  # the kept row, as the interrupted run wrote it
    assert all(r["experiment"] == "result_ablation_2d" and r["dataset"] == "sim_lift_panda_100" for r in rows)

    # Another condition, or the checkpoint trained on, is not these episodes: what was kept is cleared.
    assert len(runner.kept_episodes(keep, runner.eval_jobs(exp, str(checkpoint), "camera+layout"))) == 0
    kept = runner.kept_episodes(keep, jobs)
    kept.put("lift-panda-0001000", first)
    two_workers = load_experiment_config("result_ablation_2d", [*TWO_EPISODES[:1], "eval.workers=2", *TWO_EPISODES[2:]])
    assert len(runner.kept_episodes(keep, runner.eval_jobs(two_workers, str(checkpoint), "official"))) == 1
    with checkpoint.open("ab") as f:
        f.write(b"\0")  # retrained: other bytes
    assert len(runner.kept_episodes(keep, jobs)) == 0


def test_a_damaged_kept_episode_is_named_with_its_file(tmp_path):
    exp = load_experiment_config("result_ablation_2d", TWO_EPISODES)
    jobs = runner.eval_jobs(exp, str(CHECKPOINT), "official")
    kept = runner.kept_episodes(tmp_path / "kept", jobs)
    kept.path("lift-panda-0001000").write_bytes(b"truncated")
    with pytest.raises(RuntimeError, match=r"lift-panda-0001000\.pkl\.z: unreadable kept evaluation episode"):
        runner.run_episodes(jobs[0], kept=kept)


def test_kept_episodes_packed_on_one_machine_resume_on_another(tmp_path, monkeypatch):
    from dexbev.io import KeptResults

    exp = load_experiment_config("result_ablation_2d", TWO_EPISODES)
    jobs = runner.eval_jobs(exp, str(CHECKPOINT), "official")
    here = tmp_path / "here" / ".result_ablation_2d__official.episodes"
    ran = []
    monkeypatch.setattr(runner, "rollout", recorded_rollout(ran, stop_after=1))  # the session ends in the second
    with pytest.raises(KeyboardInterrupt):
        runner.evaluate(exp, str(CHECKPOINT), "official", progress=False, keep=here)
    first = runner.kept_episodes(here, jobs).get("lift-panda-0001000")
    pack = KeptResults.existing(here).pack(tmp_path / "commit" / "result_ablation_2d__official.json.gz")

    there = tmp_path / "there" / ".result_ablation_2d__official.episodes"  # a fresh machine: nothing kept
    assert KeptResults.unpack(pack, there) == 1 and KeptResults.unpack(pack, there) == 0
    monkeypatch.setattr(runner, "rollout", recorded_rollout(ran))
    rows = runner.evaluate(exp, str(CHECKPOINT), "official", progress=False, keep=there)
    assert ran == [1000, 1001]  # only the second seed ran there
    assert {k: rows[0][k] for k in first} == first  # the first episode's row, as the first machine wrote it

    # A folder kept for another identity (another checkpoint or condition) is left to the job that opens it.
    other = runner.kept_episodes(tmp_path / "other", runner.eval_jobs(exp, str(CHECKPOINT), "camera+layout"))
    assert KeptResults.unpack(pack, other.folder) == 0 and len(other) == 0
    (tmp_path / "bad.json.gz").write_bytes(b"not gzip")
    with pytest.raises(RuntimeError, match=r"bad\.json\.gz: not a packed folder of kept results"):
        KeptResults.unpack(tmp_path / "bad.json.gz", tmp_path / "x")


def test_workers_read_the_kept_episodes_and_keep_their_own(tmp_path, capsys):
    exp = load_experiment_config("result_ablation_2d", [*TWO_EPISODES[:1], "eval.workers=2", *TWO_EPISODES[2:]])
    keep = tmp_path / ".result_ablation_2d__official.episodes"
    jobs = runner.eval_jobs(exp, str(CHECKPOINT), "official")
    assert [j.seeds for j in jobs] == [(1000,), (1001,)]
    kept_row = {"robot": "panda", "task": "lift", "condition": "official", "seed": 1000, "success": True, "steps": 7}
    runner.kept_episodes(keep, jobs).put("lift-panda-0001000", kept_row)  # a worker of an earlier run finished it
    rows = runner.evaluate(exp, str(CHECKPOINT), "official", progress=True, keep=keep)
    assert [r["seed"] for r in rows] == [1000, 1001]
    assert {k: rows[0][k] for k in kept_row} == kept_row  # read, not run again
    assert rows[1]["steps"] > 0 and rows[1]["checkpoint"] == str(CHECKPOINT)  # run by the second worker
    printed = capsys.readouterr()
    assert "reading 1 episodes an interrupted run finished" in printed.out and "2/2" in printed.err
    assert len(runner.kept_episodes(keep, jobs)) == 2  # the worker kept its episode too
