"""The graph on a cluster: the data stages' shards run as steps on two Celery workers (a real Redis broker), and the
stores and the cache they write are the ones a single process writes, byte for byte."""

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import dagster as dg
import pytest

from tests.conftest import SIM_OVERRIDES

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
DATASET = "sim_lift_panda"
#: What the stages write: the generated LeRobot dataset, the raw and aligned stores, the BEV cache.
WRITTEN = ("work/sources", "raw", "aligned", "cache")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def redis_url(tmp_path):
    server = shutil.which("redis-server")
    assert server, "redis-server is missing: `make setup` installs it (Debian package redis-server)"
    port = _free_port()
    proc = subprocess.Popen(
        [
            server,
            "--port",
            str(port),
            "--bind",
            "127.0.0.1",
            "--save",
            "",
            "--appendonly",
            "no",
            "--dir",
            str(tmp_path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5) as s:
                s.sendall(b"PING\r\n")
                if s.recv(16).startswith(b"+PONG"):
                    break
        except OSError:
            time.sleep(0.1)
    else:
        proc.kill()
        pytest.fail("redis-server did not answer PING within 20 s")
    yield f"redis://127.0.0.1:{port}"
    proc.terminate()
    proc.wait(timeout=10)


def _stop_groups(procs: list[subprocess.Popen]) -> None:
    """SIGTERM to each process group (a Celery worker's warm shutdown), SIGKILL to what is left after 20 s."""
    for p in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 20
    for p in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)  # the group's `celery` too, whether or not the wrapper went
        p.wait()


def _files(root: Path) -> dict[str, bytes]:
    out = {}
    for sub in WRITTEN:
        for p in sorted((root / sub).rglob("*")):
            if p.is_file() and not p.name.startswith("."):
                out[str(p.relative_to(root))] = p.read_bytes()
    return out


def test_celery_workers_build_the_single_process_stores(tmp_path, redis_url):
    from dexbev.pipeline import run

    storage = tmp_path / "store"
    # The reference: one process, no Dagster (the cache's own process pool off).
    run(DATASET, storage, [*SIM_OVERRIDES, "cache.workers=1"], stages=("raw", "aligned", "cache"), progress=False)
    reference = _files(storage)
    assert any(k.startswith("cache/") and k.endswith("bev_rgb.rows") for k in reference)
    storage.rename(tmp_path / "reference")

    home = tmp_path / "home"
    home.mkdir()
    (home / "dagster.yaml").write_text("telemetry:\n  enabled: false\n")
    env = {
        **os.environ,
        "DAGSTER_HOME": str(home),
        "DEXBEV_STORAGE": str(storage),
        "DEXBEV_ENV": "smoke",  # the overrides above
        "DEXBEV_EXECUTOR": "celery",
        "DEXBEV_SHARD_EPISODES": "1",  # one episode a step: each stage fans out to both workers
        "CELERY_BROKER_URL": f"{redis_url}/0",
        "CELERY_RESULT_BACKEND": f"{redis_url}/1",
        "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",  # dagster-celery starts `celery`
    }
    with dg.DagsterInstance.from_config(str(home)) as instance:
        instance.add_dynamic_partitions("dataset", [DATASET])
    config = ROOT / "deploy" / "executor-celery.yaml"
    workers, logs = [], []
    try:
        for name in ("w1", "w2"):
            log = open(tmp_path / f"{name}.log", "w")  # noqa: SIM115  closed below
            logs.append(log)
            cmd = [str(BIN / "dagster-celery"), "worker", "start", "-A", "dagster_celery.app", "-y", str(config)]
            cmd += ["-q", "dexbev", "-n", name, "--", "--concurrency=1", "--pool=solo"]
            # A session of its own: `dagster-celery worker start` runs `celery` as its child, and both must go.
            worker = subprocess.Popen(
                cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
            )
            workers.append(worker)
        cmd = [str(BIN / "dagster"), "asset", "materialize", "-m", "workflows.definitions", "-c", str(config)]
        cmd += ["--select", "raw_episodes,aligned_episodes,bev_cache", "--partition", DATASET]
        out = open(tmp_path / "run.log", "w+")  # noqa: SIM115  closed below
        logs.append(out)
        materialize = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 900
        while materialize.poll() is None and time.monotonic() < deadline:
            if any(w.poll() is not None for w in workers):  # a worker that died would leave its steps queued
                materialize.kill()
            time.sleep(1)
        if materialize.poll() is None:
            materialize.kill()
        materialize.wait()
        text = "".join(f"--- {n}\n" + (tmp_path / f"{n}.log").read_text()[-2000:] for n in ("run", "w1", "w2"))
        assert materialize.returncode == 0, text
    finally:
        _stop_groups(workers)
        for log in logs:
            log.close()

    with dg.DagsterInstance.from_config(str(home)) as instance:
        (record,) = instance.get_run_records()
        events = instance.all_logs(record.dagster_run.run_id)
    ran_on = {}
    for e in events:
        if e.dagster_event is not None and e.dagster_event.is_engine_event and e.step_key:
            worker = e.dagster_event.engine_event_data.metadata.get("Celery worker")
            if worker is not None:
                ran_on[e.step_key] = worker.value
    assert {w.split("@")[0] for w in ran_on.values()} == {"w1", "w2"}, ran_on
    sharded = [k for k in ran_on if "[" in k]  # mapped steps: raw_simulate[seeds_0_0], raw_ingest[...], ...
    assert len(sharded) >= 6, ran_on
    for stage in ("raw_simulate", "raw_ingest", "cache_build"):
        assert len([k for k in sharded if f".{stage}[" in k]) == 2, ran_on

    built = _files(storage)
    assert sorted(built) == sorted(reference)
    different = [k for k in reference if built[k] != reference[k]]
    assert not different, different
