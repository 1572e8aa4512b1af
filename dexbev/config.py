"""Hydra configs from the project's ``conf/`` directory, composed without changing the working dir."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf


def conf_dir() -> Path:
    """``$DEXBEV_CONF_DIR``, or ``conf/`` at the repository root."""
    path = Path(os.environ.get("DEXBEV_CONF_DIR", Path(__file__).resolve().parents[1] / "conf"))
    if not path.is_dir():
        raise FileNotFoundError(f"config directory {path} does not exist (set DEXBEV_CONF_DIR)")
    return path


def load_config(name: str, overrides: Sequence[str] = ()) -> DictConfig:
    """Compose ``conf/<name>.yaml`` with Hydra overrides such as ``["width=320", "bev.extent=2.0"]``."""
    with initialize_config_dir(config_dir=str(conf_dir()), job_name="dexbev"):
        cfg = compose(config_name=name, overrides=list(overrides))
    OmegaConf.set_readonly(cfg, True)
    return cfg
