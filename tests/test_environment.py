"""The locked environment: pinned packages present, pip check clean, the antlr4 trap closed."""

import importlib.metadata as md
import os
import shutil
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
    [
        "dagster",
        "dagster-webserver",
        "hydra-core",
        "torch",
        "lerobot",
        "mcap",
        "pyarrow",
        "open3d",
        "mujoco",
        "wandb",
        "duckdb",
        "robosuite",
        "h5py",
        "numba",
        "antlr4-python3-runtime",
        "ruff",
        "import-linter",
    ],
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


def _shared_dependencies() -> Path | None:
    """The cached dependency environment this checkout's .venv reads (None: .venv is not bootstrap's)."""
    marker = ROOT / ".venv" / ".dexbev-deps"
    return Path(marker.read_text().strip()) if marker.is_file() else None


def _bare_checkout(dst: Path) -> Path:
    """What `scripts/bootstrap.sh` needs of a checkout: the script, the locks, the package and its metadata."""
    (dst / "scripts").mkdir(parents=True)
    (dst / "deploy").mkdir()
    shutil.copy2(ROOT / "scripts" / "bootstrap.sh", dst / "scripts" / "bootstrap.sh")
    shutil.copy2(ROOT / "deploy" / "client-requirements.lock", dst / "deploy" / "client-requirements.lock")
    for name in ("requirements.lock", "pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dst / name)
    shutil.copytree(ROOT / "dexbev", dst / "dexbev", ignore=shutil.ignore_patterns("__pycache__"))
    return dst


@pytest.mark.skipif(_shared_dependencies() is None, reason="this checkout's .venv was not made by scripts/bootstrap.sh")
def test_two_checkouts_each_import_their_own_code(tmp_path):
    deps = _shared_dependencies()
    env = {**os.environ, "DEXBEV_VENV_CACHE": str(deps.parent)}
    clones = [_bare_checkout(tmp_path / name) for name in ("first", "second")]

    def bootstrap(clone):
        run = subprocess.run(
            ["bash", "scripts/bootstrap.sh"], cwd=clone, env=env, capture_output=True, text=True, timeout=900
        )
        assert run.returncode == 0, run.stdout + run.stderr

    def imported(clone) -> Path:
        code = "import dexbev, pathlib; print(pathlib.Path(dexbev.__file__).resolve())"
        run = subprocess.run([clone / ".venv" / "bin" / "python", "-c", code], cwd="/", capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        return Path(run.stdout.strip())

    for clone in clones:
        bootstrap(clone)
    bootstrap(clones[0])  # again, after the second clone: nothing of the second may leak into the first
    for clone in clones:
        assert imported(clone) == clone.resolve() / "dexbev" / "__init__.py"
        # its console scripts run its own interpreter, which reads the shared dependencies
        assert (clone / ".venv" / "bin" / "pytest").read_text().startswith(f"#!{clone / '.venv' / 'bin' / 'python'}")
        assert (clone / ".venv" / ".dexbev-deps").read_text().strip() == str(deps)
    # A checkout of the old layout (.venv a symlink to the shared environment) gets its own, and an
    # interrupted build (its marker says so) is built again; the shared environment is left as it was.
    shutil.rmtree(clones[0] / ".venv")
    (clones[0] / ".venv").symlink_to(deps)
    bootstrap(clones[0])
    (clones[1] / ".venv" / ".dexbev-deps").write_text("building\n")
    bootstrap(clones[1])
    for clone in clones:
        assert not (clone / ".venv").is_symlink() and imported(clone) == clone.resolve() / "dexbev" / "__init__.py"
        assert (clone / ".venv" / ".dexbev-deps").read_text().strip() == str(deps)
    assert (deps / ".dexbev-complete").is_file()
    # Both share the robot side's cached environment too (openpi-client, numpy < 2).
    assert (
        (clones[0] / ".venv-client").resolve()
        == (clones[1] / ".venv-client").resolve()
        == (ROOT / ".venv-client").resolve()
    )
    # The shared environment holds the dependencies only, no checkout's editable install.
    assert not list(deps.glob("lib/python3.11/site-packages/dexbev-*.dist-info"))
    assert not list(deps.glob("lib/python3.11/site-packages/__editable__*dexbev*"))
