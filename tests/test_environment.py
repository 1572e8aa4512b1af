"""The locked environment: pinned packages present, pip check clean, the antlr4 trap closed."""

import importlib.metadata as md
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def locked_versions() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if line and not line.startswith("#"):
            name, version = line.split("==")
            pins[name.lower().replace("_", "-")] = version
    return pins


@pytest.mark.parametrize(
    "package",
    ["dagster", "dagster-webserver", "hydra-core", "torch", "lerobot", "mcap", "pyarrow", "open3d", "mujoco", "wandb",
     "duckdb", "robosuite", "h5py", "numba", "antlr4-python3-runtime"],
)
def test_design_card_packages_are_installed_at_the_locked_version(package):
    assert md.version(package) == locked_versions()[package]


def test_pip_check_is_clean():
    result = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_dagster_selection_parser_and_hydra_compose_share_one_antlr4():
    import dagster as dg

    selection = dg.AssetSelection.from_string('key:"x"+')
    assert selection is not None
    from dexbev.config import load_config

    cfg = load_config("demo", ["width=123", "bev.extent=2.0", "+extra=1"])
    assert (cfg.width, cfg.bev.extent, cfg.extra) == (123, 2.0, 1)
    assert md.version("antlr4-python3-runtime").startswith("4.13")


def test_only_dexbev_is_the_distribution():
    import importlib.util

    top_levels = {Path(str(f)).parts[0] for f in md.files("dexbev") or []}
    assert not top_levels & {"assets", "workflows"}
    # The project code is found from the repository root, not from site-packages.
    for name in ("assets", "workflows"):
        assert Path(importlib.util.find_spec(name).origin).resolve().parents[1] == ROOT
