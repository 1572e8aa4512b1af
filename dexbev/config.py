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
    where = str(Path(conf or conf_dir()) / "experiment" / f"{name}.yaml")
    check_experiment_names(cfg, where)
    known = dataset_names(conf)
    for dataset in cfg.datasets:
        if dataset not in known:
            raise ValueError(
                f"{where}: lists dataset {dataset!r}, which has no config conf/dataset/{dataset}.yaml "
                f"(known datasets: {known})"
            )
    return cfg


def check_experiment_names(cfg: DictConfig, where: str) -> None:
    """Every name of an experiment config that becomes part of a path (the datasets it lists, the tasks and robots
    of its evaluation cells: each episode is kept as ``<task>-<robot>-<seed>``, the cameras of its model), named
    by its key."""
    for i, dataset in enumerate(cfg.get("datasets") or []):
        check_name(dataset, "dataset", f"{where}: datasets[{i}]")
    ev = cfg.get("eval") or {}
    cells = {str(t): robots for t, robots in (ev.get("tasks") or {}).items()}
    if not cells and ev.get("task") is not None:
        cells = {ev.task: ev.get("robots") or {}}
    for task, robots in cells.items():
        key = "eval.tasks" if ev.get("tasks") else "eval.task"
        check_name(task, "task", f"{where}: {key}")
        for robot, dataset in (robots or {}).items():
            prefix = f"eval.tasks.{task}" if ev.get("tasks") else "eval.robots"
            check_name(robot, "robot", f"{where}: {prefix}")
            check_name(dataset, "dataset", f"{where}: {prefix}.{robot}")
    for i, cam in enumerate((cfg.get("model") or {}).get("cameras") or []):
        check_name(cam, "camera", f"{where}: model.cameras[{i}]")
