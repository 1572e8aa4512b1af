"""`python -m workflows.demo` end to end on a fresh instance and storage (the smallest settings)."""

import os
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def test_demo_materialises_the_graph_and_prints_results(tmp_path):
    env = {**os.environ, "DAGSTER_HOME": str(tmp_path / "home"), "DEXBEV_ENV": "smoke"}
    out = subprocess.run(
        [sys.executable, "-m", "workflows.demo", "--storage", str(tmp_path / "store")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert "| experiment | robot | condition | episodes | success_rate |" in out.stdout
    assert "dagster dev -h 127.0.0.1" in out.stdout and "asset materialize -m workflows.definitions" in out.stdout
    with duckdb.connect(str(tmp_path / "store" / "results" / "results.duckdb"), read_only=True) as con:
        assert con.sql("SELECT count(*) FROM sim_evaluation").fetchall()[0][0] == 8  # 2 robots x 4 conditions x 1
        assert con.sql("SELECT count(DISTINCT robot) FROM datasets").fetchall()[0][0] == 2
