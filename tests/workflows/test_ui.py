"""`dagster dev` serves the whole graph on 127.0.0.1, and the asset graph renders in headless Chromium."""

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.workflows.browser import chromium, page_text

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


def _stop(proc: subprocess.Popen, grace: float = 20.0) -> None:
    """End `dagster dev` and all its children: SIGTERM to the process group, SIGKILL what is left after ``grace``."""
    if _group_alive(proc.pid):
        os.killpg(proc.pid, signal.SIGTERM)
    deadline = time.time() + grace
    while _group_alive(proc.pid) and time.time() < deadline:
        time.sleep(0.2)
    if _group_alive(proc.pid):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=grace)


def wait_for_server(port: int, proc: subprocess.Popen, log: Path, timeout: float = 180.0) -> None:
    """Until the webserver answers `/server_info`; fails with the log's tail if it exits or times out first."""
    deadline = time.time() + timeout
    while True:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/server_info", timeout=2)
            return
        except OSError:
            if time.time() > deadline or proc.poll() is not None:
                raise AssertionError("dagster dev did not come up:\n" + log.read_text()[-3000:]) from None
            time.sleep(1)


@pytest.mark.skipif(chromium() is None, reason="Debian's chromium is not installed (make test-slow installs it)")
def test_dagster_dev_serves_the_asset_graph(tmp_path):
    port = _free_port()
    env = {
        **os.environ,
        "DAGSTER_HOME": str(tmp_path / "home"),
        "DEXBEV_STORAGE": str(tmp_path / "store"),
        "DEXBEV_SENSORS": "stopped",
    }
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "dagster.yaml").write_text("telemetry:\n  enabled: false\n")
    dagster = Path(sys.executable).parent / "dagster"
    proc = subprocess.Popen(
        [str(dagster), "dev", "-h", "127.0.0.1", "-p", str(port)],
        cwd=ROOT,
        env=env,
        stdout=open(tmp_path / "dagster_dev.log", "wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        wait_for_server(port, proc, tmp_path / "dagster_dev.log")
        data = ["dataset_config", "raw_episodes", "aligned_episodes", "bev_cache"]
        text = page_text(
            f"http://127.0.0.1:{port}/locations/dexbev/asset-groups/data", data, screenshot=tmp_path / "data.png"
        )
        assert all(name in text for name in data), text[:2000]
        catalog = ["real_robot_results", "results_db"]
        text = page_text(f"http://127.0.0.1:{port}/assets", catalog)
        assert all(name in text for name in catalog), text[:2000]
        # The per-experiment keys, under their prefixes (the flat catalog is a virtualised list, which
        # renders only its first rows: with every experiment in conf/, training_run/* is not among them).
        for prefix in ("training_run", "sim_evaluation"):
            text = page_text(f"http://127.0.0.1:{port}/assets/{prefix}", [prefix, "demo", "ladder_state"])
            assert all(name in text for name in (prefix, "demo", "ladder_state")), text[:2000]
    finally:
        _stop(proc)
    assert proc.poll() is not None and not _group_alive(proc.pid)
