"""A run whose process is killed with SIGKILL does not stay STARTED for ever (a real kill, a real instance); a run
whose process lives is left alone, by the dead-run sensor and by a stopping UI."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import dagster as dg

from workflows.dev import cancel_cut_off_runs
from workflows.sensors import mark_dead_runs_failed

ROOT = Path(__file__).resolve().parents[2]


def test_a_killed_run_is_marked_failed(tmp_path, monkeypatch):
    home = tmp_path / "home"
    home.mkdir()
    shutil.copyfile(ROOT / "deploy" / "dagster.yaml", home / "dagster.yaml")  # the project's instance config
    env = {**os.environ, "DAGSTER_HOME": str(home), "DEXBEV_STORAGE": str(tmp_path / "store"), "DEXBEV_ENV": "smoke"}
    with dg.DagsterInstance.from_config(str(home)) as instance:
        assert instance.run_monitoring_enabled
        instance.add_dynamic_partitions("dataset", ["sim_lift_panda_100"])
    cmd = [
        str(Path(sys.executable).parent / "dagster"),
        "asset",
        "materialize",
        "-m",
        "workflows.definitions",
        "--select",
        "raw_episodes",
        "--partition",
        "sim_lift_panda_100",
    ]  # generates 100 sim demos: minutes, so the kill lands inside it (3 can finish first)
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.time() + 180
        run_id = None
        while time.time() < deadline and run_id is None:
            time.sleep(0.5)
            with dg.DagsterInstance.from_config(str(home)) as instance:
                for run in instance.get_runs():
                    if (
                        run.status == dg.DagsterRunStatus.STARTED
                        and instance.get_records_for_run(run.run_id, of_type=dg.DagsterEventType.STEP_START).records
                    ):
                        run_id = run.run_id
        assert run_id, "the run never started its step"
        with dg.DagsterInstance.from_config(str(home)) as instance:
            assert mark_dead_runs_failed(instance, grace_s=0) == []  # its process is alive: left alone
        monkeypatch.setenv("DAGSTER_HOME", str(home))
        assert cancel_cut_off_runs("the UI stopped") == []  # stopping a UI leaves another process's run alone
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    with dg.DagsterInstance.from_config(str(home)) as instance:
        assert instance.get_run_by_id(run_id).status == dg.DagsterRunStatus.STARTED  # what Dagster alone leaves
        assert mark_dead_runs_failed(instance, grace_s=0) == [run_id]
        assert instance.get_run_by_id(run_id).status == dg.DagsterRunStatus.FAILURE
        assert mark_dead_runs_failed(instance, grace_s=0) == []
