"""The dataset templates in docs/examples compose like the shipped configs."""

import shutil
from pathlib import Path

import pytest

from dexbev.config import conf_dir
from dexbev.data.checks import load_dataset_config

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"


@pytest.mark.parametrize("template", sorted(p.name for p in EXAMPLES.glob("dataset_*.yaml")))
def test_template_composes(template, tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    shutil.copytree(conf_dir(), conf)
    text = (EXAMPLES / template).read_text()
    name = next(line.split(":", 1)[1].strip() for line in text.splitlines() if line.startswith("name:"))
    (conf / "dataset" / f"{name}.yaml").write_text(text)
    monkeypatch.setenv("DEXBEV_CONF_DIR", str(conf))
    cfg = load_dataset_config(name)
    assert cfg.source.type in ("lerobot", "mcap") and cfg.robot.name and cfg.temporal.v_std > 0
