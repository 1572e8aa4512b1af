"""One materialisation against a Dagster instance on Postgres (Debian's server, on loopback, for this test only)."""

import getpass
import glob
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import dagster as dg
import pytest

pytestmark = pytest.mark.slow
BIN = sorted(glob.glob("/usr/lib/postgresql/*/bin"))


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _as_postgres(cmd: list[str], **kw):
    """Postgres refuses to run as root: run its tools as the `postgres` user the package created."""
    if getpass.getuser() == "root":
        cmd = ["runuser", "-u", "postgres", "--", *cmd]
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw)


@pytest.fixture
def postgres():
    if not BIN or (getpass.getuser() == "root" and shutil.which("runuser") is None):
        pytest.skip("Debian's postgresql is not installed (make test-slow installs it)")
    pytest.importorskip("dagster_postgres")
    # Outside pytest's tmp folder, which the postgres user may not enter.
    root = Path(tempfile.mkdtemp(prefix="dexbev-pg-"))
    data = root / "data"
    data.mkdir()
    if getpass.getuser() == "root":
        for p in (root, data):
            shutil.chown(p, "postgres", "postgres")
    port = _port()
    pg = BIN[-1]
    try:
        _as_postgres([f"{pg}/initdb", "-D", str(data), "--auth=trust", "-U", "postgres"])
        _as_postgres(
            [
                f"{pg}/pg_ctl",
                "-D",
                str(data),
                "-l",
                str(root / "pg.log"),
                "-w",
                "-o",
                f"-p {port} -k {root} -c listen_addresses=127.0.0.1",
                "start",
            ]
        )
        try:
            _as_postgres([f"{pg}/createdb", "-h", "127.0.0.1", "-p", str(port), "-U", "postgres", "dagster"])
            yield port
        finally:
            _as_postgres([f"{pg}/pg_ctl", "-D", str(data), "-m", "immediate", "stop"])
    finally:
        shutil.rmtree(root, ignore_errors=True)


def test_one_materialisation_on_a_postgres_instance(postgres, tmp_path, monkeypatch):
    from assets.dataset_config import dataset_config
    from assets.resources import Hydra, Storage

    home = tmp_path / "home"
    home.mkdir()
    template = os.path.dirname(__file__) + "/../../deploy/dagster-postgres.yaml"
    (home / "dagster.yaml").write_text(open(template).read())
    for var, value in {
        "DAGSTER_PG_HOST": "127.0.0.1",
        "DAGSTER_PG_PORT": str(postgres),
        "DAGSTER_PG_USER": "postgres",
        "DAGSTER_PG_PASSWORD": "",
        "DAGSTER_PG_DB": "dagster",
    }.items():
        monkeypatch.setenv(var, value)
    instance = dg.DagsterInstance.from_config(str(home))
    try:
        assert type(instance.run_storage).__name__ == "PostgresRunStorage"
        instance.add_dynamic_partitions("dataset", ["sim_lift_panda"])
        start = time.perf_counter()
        result = dg.materialize(
            [dataset_config],
            instance=instance,
            partition_key="sim_lift_panda",
            resources={"hydra": Hydra(), "storage": Storage(root=str(tmp_path / "store"))},
        )
        assert result.success
        event = instance.get_latest_materialization_event(dg.AssetKey("dataset_config"))
        assert event is not None and event.asset_materialization.partition == "sim_lift_panda"
        assert time.perf_counter() - start < 120
    finally:
        instance.dispose()
