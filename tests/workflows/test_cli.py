"""The README's command: `dagster asset materialize -m workflows.definitions --select bev_cache --partition <name>`."""

import os
import subprocess
import sys
from pathlib import Path

import dagster as dg

from tests.conftest import SIM_OVERRIDES
from workflows.resources import resources_for

ROOT = Path(__file__).resolve().parents[2]


def test_cli_materialises_one_partition(sim_storage, tmp_path):
    storage, out = sim_storage
    # The smoke environment's dataset overrides are the session's: the stages find their work done.
    assert resources_for("smoke")["hydra"].dataset_overrides == SIM_OVERRIDES
    home = tmp_path / "home"
    home.mkdir()
    (home / "dagster.yaml").write_text("telemetry:\n  enabled: false\n")
    env = {**os.environ, "DAGSTER_HOME": str(home), "DEXBEV_STORAGE": str(storage), "DEXBEV_ENV": "smoke"}
    with dg.DagsterInstance.from_config(str(home)) as instance:
        instance.add_dynamic_partitions("dataset", ["sim_lift_panda"])
    dagster = Path(sys.executable).parent / "dagster"
    cmd = [
        str(dagster),
        "asset",
        "materialize",
        "-m",
        "workflows.definitions",
        "--select",
        "bev_cache",
        "--partition",
        "sim_lift_panda",
    ]
    result = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    with dg.DagsterInstance.from_config(str(home)) as instance:
        event = instance.get_latest_materialization_event(dg.AssetKey("bev_cache"))
        assert event.asset_materialization.partition == "sim_lift_panda"
        assert event.asset_materialization.metadata["samples"].value == out["cache"]["samples"]
