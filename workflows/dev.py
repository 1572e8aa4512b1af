"""`make ui` (`python -m workflows.dev [dagster dev options]`): the UI and the daemon for this project, safe to
start and to stop.

* `DAGSTER_HOME` defaults to `.dagster_home/`, with the project's instance config (deploy/dagster.yaml: two runs
  at a time, one step per experiment, run monitoring), as `make demo` sets it up; the host defaults to 127.0.0.1.
* Heavy datasets and experiments are opt-in (`automation: on_demand`; `python -m workflows.track <dataset>`).
* It stops on Ctrl-C, and on `kill <pid>` (SIGTERM) even when started in the background. Plain `dagster dev &`
  does not: a background job starts with SIGINT ignored, and `dagster dev` handles SIGTERM with SIGINT's handler,
  so it ignores both, and its daemon goes on launching runs. This wrapper restores SIGINT's default before it
  starts `dagster dev` in its place (same pid), which then shuts the webserver and the daemon down cleanly.
"""

from __future__ import annotations

import os
import shutil
import signal
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def dev_command(argv: list[str]) -> list[str]:
    dagster = Path(sys.executable).parent / "dagster"
    args = list(argv)
    if not any(a in ("-h", "--host") or a.startswith("--host=") for a in args):
        args = ["-h", "127.0.0.1", *args]
    return [str(dagster), "dev", *args]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    os.environ.setdefault("DAGSTER_HOME", str(ROOT / ".dagster_home"))
    home = Path(os.environ["DAGSTER_HOME"])
    home.mkdir(parents=True, exist_ok=True)
    if not (home / "dagster.yaml").exists():
        shutil.copyfile(ROOT / "deploy" / "dagster.yaml", home / "dagster.yaml")
    os.environ.setdefault("WANDB_MODE", "offline")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    command = dev_command(argv)
    print(f"DAGSTER_HOME={home} {' '.join(command)}  (pid {os.getpid()}: Ctrl-C or `kill {os.getpid()}` stops it)")
    sys.stdout.flush()
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # kept across exec; Python then installs its KeyboardInterrupt
    os.execv(command[0], command)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
