"""`make ui` (workflows/dev.py) stops on SIGTERM even when started as a background job, with SIGINT ignored,
where plain `dagster dev` would ignore both (docs/platform.md); it also installs the project's instance config."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.workflows.test_ui import _free_port, _group_alive, _stop, wait_for_server

ROOT = Path(__file__).resolve().parents[2]


def _ignore_sigint():  # what a shell does for `cmd &`
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_background_ui_stops_on_sigterm(tmp_path):
    port = _free_port()
    home = tmp_path / "home"
    env = {
        **os.environ,
        "DAGSTER_HOME": str(home),
        "DEXBEV_STORAGE": str(tmp_path / "store"),
        "DEXBEV_SENSORS": "stopped",
    }
    log = tmp_path / "dev.log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "workflows.dev", "-p", str(port)],
        cwd=ROOT,
        env=env,
        stdout=open(log, "wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        preexec_fn=_ignore_sigint,
    )
    try:
        wait_for_server(port, proc, log)
        assert (home / "dagster.yaml").read_text() == (ROOT / "deploy" / "dagster.yaml").read_text()
        os.kill(proc.pid, signal.SIGTERM)  # `kill <pid>`, to the process alone, not its group
        try:
            code = proc.wait(timeout=60)  # reaps it: a zombie leader would keep the group "alive"
        except subprocess.TimeoutExpired:
            raise AssertionError("still running 60 s after SIGTERM:\n" + log.read_text()[-3000:]) from None
        deadline = time.time() + 30
        while _group_alive(proc.pid) and time.time() < deadline:  # the webserver, the daemon, the code server
            time.sleep(0.5)
        assert code == 0 and not _group_alive(proc.pid), log.read_text()[-3000:]
        assert "Shutting down Dagster services" in log.read_text()
    finally:
        _stop(proc)


def test_the_project_instance_queues_runs_two_at_a_time(tmp_path):
    """deploy/dagster.yaml, as `make ui` and `make demo` install it: a queued run coordinator that launches at most
    2 runs (2 cores) and one run per experiment tag at a time, and no pool limit (a killed run's slots would outlive
    it where no daemon frees them); the Postgres template limits each experiment's pool to one step."""
    import shutil

    import dagster as dg

    home = tmp_path / "home"
    home.mkdir()
    shutil.copyfile(ROOT / "deploy" / "dagster.yaml", home / "dagster.yaml")
    instance = dg.DagsterInstance.from_config(str(home))
    try:
        assert type(instance.run_coordinator).__name__ == "QueuedRunCoordinator"
        config = instance.get_concurrency_config()  # what the daemon's run queue reads
        assert config.run_queue_config.max_concurrent_runs == 2
        limits = config.run_queue_config.tag_concurrency_limits
        assert [(x["key"], x["value"], x["limit"]) for x in limits] == [
            ("dexbev/experiment", {"applyLimitPerUniqueValue": True}, 1)
        ]
        assert config.pool_config.default_pool_limit is None
    finally:
        instance.dispose()
    import yaml

    shared = yaml.safe_load((ROOT / "deploy" / "dagster-postgres.yaml").read_text())
    assert shared["concurrency"]["pools"]["default_limit"] == 1
    assert shared["run_monitoring"]["free_slots_after_run_end_seconds"] > 0
