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


def dataset_names() -> list[str]:
    """The datasets declared in ``conf/dataset/``."""
    return sorted(p.stem for p in (conf_dir() / "dataset").glob("*.yaml"))


def load_dataset_config(name: str, overrides: Sequence[str] = ()) -> DictConfig:
    """Compose ``conf/dataset/<name>.yaml`` (with its robot, BEV, temporal, alignment and cache groups)."""
    from dexbev.names import check_name

    check_name(name, "dataset")
    path = conf_dir() / "dataset" / f"{name}.yaml"
    if not path.exists():
        raise ValueError(f"unknown dataset {name!r}: {path} does not exist; known datasets: {dataset_names()}")
    cfg = load_config(f"dataset/{name}", overrides)
    if cfg.get("name") != name:
        raise ValueError(f"{path}: its `name` is {cfg.get('name')!r}; it must equal the file name {name!r}")
    return cfg


def config_hash(cfg: DictConfig | dict, *upstream: str) -> str:
    """A short, stable hash of a resolved config (and of upstream hashes): a stage's identity."""
    import hashlib
    import json

    data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else cfg
    text = json.dumps([data, list(upstream)], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def replace_sections(cfg: DictConfig, **sections) -> DictConfig:
    """A read-only copy of ``cfg`` with whole top-level sections replaced (e.g. another ``source``)."""
    data = OmegaConf.to_container(cfg, resolve=True)
    data.update(sections)
    out = OmegaConf.create(data)
    OmegaConf.set_readonly(out, True)
    return out
