"""Hydra configs from the project's ``conf/`` directory, composed without changing the working dir."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from dexbev.names import check_name
from dexbev.paths import project_root


def conf_dir() -> Path:
    """``$DEXBEV_CONF_DIR``, or ``conf/`` at the repository root."""
    path = Path(os.environ.get("DEXBEV_CONF_DIR", project_root() / "conf"))
    if not path.is_dir():
        raise FileNotFoundError(f"config directory {path} does not exist (set DEXBEV_CONF_DIR)")
    return path


def load_config(name: str, overrides: Sequence[str] = (), conf: Path | None = None) -> DictConfig:
    """Compose ``conf/<name>.yaml`` with Hydra overrides such as ``["width=320", "bev.extent=2.0"]``.

    ``conf`` is the config directory (default: ``conf_dir()``).
    """
    import yaml
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    where = Path(conf or conf_dir()) / f"{name}.yaml"
    try:
        with initialize_config_dir(config_dir=str(Path(conf or conf_dir()).resolve()), job_name="dexbev"):
            cfg = compose(config_name=name, overrides=list(overrides))
    except yaml.YAMLError as err:  # the mark in the message names the file that is broken (this one or one it includes)
        raise ValueError(f"{where}: invalid YAML: {' '.join(str(err).split())}") from err
    except (HydraException, OmegaConfBaseException) as err:
        raise ValueError(f"{where}: the config does not compose: {' '.join(str(err).split())}") from err
    OmegaConf.set_readonly(cfg, True)
    return cfg


def config_names(group: str, conf: Path | None = None) -> list[str]:
    """The configs of a group (``conf/<group>/*.yaml``), by file name."""
    return sorted(p.stem for p in (Path(conf or conf_dir()) / group).glob("*.yaml"))


def load_named_config(group: str, name: str, overrides: Sequence[str] = (), conf: Path | None = None) -> DictConfig:
    """Compose ``conf/<group>/<name>.yaml`` (a ``# @package _global_`` file with its own defaults)."""

    check_name(name, group)
    path = Path(conf or conf_dir()) / group / f"{name}.yaml"
    if not path.exists():
        raise ValueError(f"unknown {group} {name!r}: {path} does not exist; known: {config_names(group, conf)}")
    cfg = load_config(f"{group}/{name}", overrides, conf)
    if cfg.get("name") != name:
        raise ValueError(f"{path}: its `name` is {cfg.get('name')!r}; it must equal the file name {name!r}")
    return cfg


def dataset_names(conf: Path | None = None) -> list[str]:
    return config_names("dataset", conf)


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


def experiment_names(conf: Path | None = None) -> list[str]:
    return config_names("experiment", conf)


def load_experiment_config(name: str, overrides: Sequence[str] = (), conf: Path | None = None) -> DictConfig:
    """Compose ``conf/experiment/<name>.yaml`` (with its model and train groups)."""

    cfg = load_named_config("experiment", name, overrides, conf)
    known = dataset_names(conf)
    for dataset in cfg.datasets:
        check_name(dataset, "dataset")
        if dataset not in known:
            raise ValueError(
                f"{Path(conf or conf_dir()) / 'experiment' / f'{name}.yaml'}: lists dataset {dataset!r}, which "
                f"has no config conf/dataset/{dataset}.yaml (known datasets: {known})"
            )
    return cfg
