"""`make ui` (workflows/dev.py) stops on SIGTERM even when started as a background job, with SIGINT ignored,
where plain `dagster dev` would ignore both (docs/platform.md); it also installs the project's instance config."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.workflows.test_ui import _free_port, _stop, wait_for_server

ROOT = Path(__file__).resolve().parents[2]


def _ignore_sigint():  # what a shell does for `cmd &`
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _procs() -> dict[int, tuple[str, int, int]]:
    """Live processes from /proc: pid -> (state, parent, session)."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            out[int(stat.parent.name)] = (fields[0], int(fields[1]), int(fields[3]))
    return out


def _ui_processes(wrapper: int) -> set[int]:
    """The wrapper, and every process of the session `dagster dev` runs in (the wrapper's child leads it): the
    webserver, the daemon, the code server and run workers, however they were reparented."""
    procs = _procs()
    sessions = {pid for pid, (_, parent, _) in procs.items() if parent == wrapper}
    return {wrapper, *(pid for pid, (_, _, sid) in procs.items() if sid in sessions)}


def test_stopping_the_ui_ends_its_processes_and_cancels_the_run_in_flight(tmp_path):
    """`make ui` started as a background job (SIGINT ignored), a real run in flight (sim_lift_panda_100's raw stage,
    launched by the daemon from the queue), then `kill <pid>`: the wrapper, `dagster dev`, its webserver, daemon,
    code server and the run worker are all gone within STOP_S, and the run is CANCELED, not left STARTED."""
    import dagster as dg
    from dagster_graphql import DagsterGraphQLClient

    from workflows.dev import STOP_S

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
        instance = dg.DagsterInstance.from_config(str(home))
        # 100 demos: minutes of work, so the run is still generating when the UI stops (3 demos can finish first)
        instance.add_dynamic_partitions("dataset", ["sim_lift_panda_100"])
        run_id = DagsterGraphQLClient("127.0.0.1", port_number=port).submit_job_execution(
            "__ASSET_JOB", asset_selection=[["raw_episodes"]], tags={"dagster/partition": "sim_lift_panda_100"}
        )
        deadline = time.time() + 120
        while instance.get_run_by_id(run_id).status != dg.DagsterRunStatus.STARTED:  # the daemon launched it
            assert time.time() < deadline, log.read_text()[-3000:]
            time.sleep(0.5)
        while not instance.all_logs(run_id, of_type=dg.DagsterEventType.STEP_START):  # into the stage
            assert time.time() < deadline, log.read_text()[-3000:]
            time.sleep(0.5)
        time.sleep(2)  # the run worker is generating demos
        ui = _ui_processes(proc.pid)
        assert len(ui) >= 6, ui  # wrapper, dagster dev, webserver, daemon, code server, run worker...
        stopped = time.time()
        os.kill(proc.pid, signal.SIGTERM)  # `kill <pid>`, to the process alone, not its group
        try:
            code = proc.wait(timeout=STOP_S + 10)
        except subprocess.TimeoutExpired:
            raise AssertionError("still running after SIGTERM:\n" + log.read_text()[-3000:]) from None
        assert code == 0 and time.time() - stopped < STOP_S, log.read_text()[-3000:]
        left = set(_procs()) & ui
        assert not left, f"still running: {left}\n" + log.read_text()[-3000:]
        run = instance.get_run_by_id(run_id)
        assert run.status in (dg.DagsterRunStatus.CANCELED, dg.DagsterRunStatus.FAILURE), run.status
        assert "stopped the UI and its processes" in log.read_text()
        instance.dispose()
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
