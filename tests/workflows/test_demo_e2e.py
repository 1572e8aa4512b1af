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
    assert "| experiment | robot | condition | success | success_pct | wilson_95 |" in out.stdout
    assert "-m workflows.dev -p 3000" in out.stdout and "asset materialize -m workflows.definitions" in out.stdout
    assert "its `camera` and `mount` rows equal `official` by construction" in out.stdout
    assert "Failed checks:" in out.stdout or "Every asset check passed." in out.stdout
    reports = tmp_path / "store" / "reports"
    for name in ("tab1_official.md", "tab2_mutated.md", "tab3_real_robot.md", "training_loss.png"):
        assert str(reports / name) in out.stdout and (reports / name).is_file()
    with duckdb.connect(str(tmp_path / "store" / "results" / "results.duckdb"), read_only=True) as con:
        per_experiment = dict(con.sql("SELECT experiment, count(*) FROM sim_evaluation GROUP BY 1").fetchall())
        assert per_experiment == {"demo": 2 * 6, "demo_dexbev": 2 * 2}  # robots x conditions x 1 episode
        assert con.sql("SELECT count(DISTINCT robot) FROM datasets").fetchall()[0][0] == 2
        assert con.sql("SELECT sum(trials) FROM real_robot WHERE source = 'published'").fetchall()[0][0] == 450
