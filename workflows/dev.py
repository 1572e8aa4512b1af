"""`make ui` (`python -m workflows.dev [dagster dev options]`): the UI and the daemon for this project, safe to
start and to stop.

* `DAGSTER_HOME` defaults to `.dagster_home/`, with the project's instance config (deploy/dagster.yaml: two runs
  at a time, one step per experiment, run monitoring), as `make demo` sets it up; the host defaults to 127.0.0.1.
* Heavy datasets and experiments are opt-in (`automation: on_demand`; `python -m workflows.track <dataset>`), so
  after `make demo` a started UI has nothing to build (tests/workflows/test_automation.py).
* **Stopping** (Ctrl-C, or `kill <pid>` even when started in the background) ends every process the UI started
  within `STOP_S` seconds: `dagster dev` runs in a process group of its own and gets SIGINT (it shuts its webserver
  and daemon down); after `GRACE_S` whatever is left of the group (the code server, in-flight run workers and
  their step processes) gets SIGTERM, then SIGKILL. Runs cut off that way (their workers gone) are marked CANCELED,
  never left STARTED; queued runs stay queued for the next start, and runs of other processes (a CLI materialisation
  in another terminal) are left alone. (Plain `dagster dev &` ignores both signals: a background job starts
  with SIGINT ignored and `dagster dev` handles SIGTERM with SIGINT's handler, and its code server and run workers
  outlive it.)
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: How long `dagster dev` gets to shut down on its own, its leftovers after SIGTERM, and after SIGKILL.
GRACE_S, TERM_S, KILL_S = 15.0, 5.0, 5.0
#: The bound of a stop: the three, plus the wrapper's own bookkeeping (marking the cut-off runs CANCELED). A run
#: whose step is mid-way when the UI stops takes all three: the multiprocess executor forwards the termination to a
#: step's process, which finishes its step first.
STOP_S = GRACE_S + TERM_S + KILL_S + 3.0


def dev_command(argv: list[str]) -> list[str]:
    dagster = Path(sys.executable).parent / "dagster"
    args = list(argv)
    if not any(a in ("-h", "--host") or a.startswith("--host=") for a in args):
        args = ["-h", "127.0.0.1", *args]
    return [str(dagster), "dev", *args]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _wait_group(proc: subprocess.Popen, seconds: float) -> bool:
    """Reap ``proc`` and wait until its whole process group is gone; False if it is still there after ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        proc.poll()
        if proc.returncode is not None and not _group_alive(proc.pid):
            return True
        time.sleep(0.2)
    proc.poll()
    return proc.returncode is not None and not _group_alive(proc.pid)


def stop_group(proc: subprocess.Popen) -> None:
    """SIGINT to `dagster dev`, then SIGTERM and SIGKILL to what is left of its group."""
    for sig, wait in ((signal.SIGINT, GRACE_S), (signal.SIGTERM, TERM_S), (signal.SIGKILL, KILL_S)):
        if not _group_alive(proc.pid):
            break
        try:
            (os.kill if sig == signal.SIGINT else os.killpg)(proc.pid, sig)
        except ProcessLookupError:
            pass
        if _wait_group(proc, wait):
            break
    proc.poll()


def cancel_cut_off_runs(message: str) -> list[str]:
    """Runs of this (single-host) instance still STARTING, STARTED or CANCELING whose worker processes are gone once
    the UI's processes are: marked CANCELED. A run whose recorded worker still lives (a `dagster asset materialize` in
    another terminal) is left alone, and so is a STARTED run with no recorded worker (`make demo`'s in-process runs);
    on a shared (Postgres) instance nothing is touched: other hosts' runs are not this UI's."""
    import dagster as dg
    from dagster._core.storage.runs import SqliteRunStorage

    from dexbev.io import pid_alive
    from workflows.sensors import run_worker_pids

    stuck = [dg.DagsterRunStatus.STARTING, dg.DagsterRunStatus.STARTED, dg.DagsterRunStatus.CANCELING]
    canceled = []
    with dg.DagsterInstance.get() as instance:
        if not isinstance(instance.run_storage, SqliteRunStorage):
            return []
        for run in instance.get_runs(dg.RunsFilter(statuses=stuck)):
            pids = run_worker_pids(instance, run.run_id)
            alive = any(pid_alive(p) for p in pids)
            if not alive and (pids or run.status != dg.DagsterRunStatus.STARTED):
                instance.report_run_canceled(run, message=message)
                canceled.append(run.run_id)
    return canceled


def _install_home() -> Path:
    os.environ.setdefault("DAGSTER_HOME", str(ROOT / ".dagster_home"))
    home = Path(os.environ["DAGSTER_HOME"])
    home.mkdir(parents=True, exist_ok=True)
    if not (home / "dagster.yaml").exists():
        shutil.copyfile(ROOT / "deploy" / "dagster.yaml", home / "dagster.yaml")
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    return home


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    home = _install_home()
    command = dev_command(argv)
    print(
        f"DAGSTER_HOME={home} {' '.join(command)}  (pid {os.getpid()}: Ctrl-C or `kill {os.getpid()}` stops it and "
        f"every process it started within {STOP_S:.0f} s)",
        flush=True,
    )
    stopping = []

    def request_stop(signum, frame):
        stopping.append(signum)

    # Caught, not ignored (a background job starts with SIGINT ignored): so `dagster dev` starts with the default.
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    # Its own group: a terminal's Ctrl-C reaches only this wrapper, which stops the whole group in order.
    proc = subprocess.Popen(command, start_new_session=True)
    while proc.poll() is None and not stopping:
        time.sleep(0.2)
    started = time.monotonic()
    stop_group(proc)
    why = f"signal {signal.Signals(stopping[0]).name}" if stopping else f"dagster dev exited ({proc.returncode})"
    canceled = cancel_cut_off_runs(f"the UI was stopped ({why}) while this run was in flight")
    print(
        f"stopped the UI and its processes in {time.monotonic() - started:.1f} s ({why})"
        + (f"; marked {len(canceled)} cut-off run(s) CANCELED: {canceled}" if canceled else ""),
        flush=True,
    )
    return 0 if stopping else int(proc.returncode or 0)


if __name__ == "__main__":
    sys.exit(main())
