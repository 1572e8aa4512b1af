"""Hydra configs from the project's ``conf/`` directory, composed without changing the working dir."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from dexbev.names import check_name
from dexbev.paths import conf_dir
from dexbev.protocol import demo_seed


def _datasets_of(cells: DictConfig) -> list[str]:
    """Every dataset of a ``task -> robot -> dataset`` map (``eval.tasks``), in its order."""
    return [str(dataset) for robots in cells.values() for dataset in robots.values()]


# The configs' own resolvers: ``${demo_seed:<task>,<robot>,<condition>,<n_episodes>}`` (a dataset's first demo seed,
# dexbev.protocol.seeds) and ``${datasets_of:${eval.tasks}}`` (an experiment's datasets from its evaluation's cells).
OmegaConf.register_resolver("demo_seed", demo_seed, replace=True)
OmegaConf.register_resolver("datasets_of", _datasets_of, replace=True)


def load_config(name: str, overrides: Sequence[str] = (), conf: Path | None = None) -> DictConfig:
    """Compose ``conf/<name>.yaml`` with Hydra overrides such as ``["width=320", "bev.extent=2.0"]``.

    ``conf`` is the config directory (default: ``conf_dir()``). A composition is kept on disk
    (``composed_cache``) until a file of the config directory changes: every process that loads the graph composes
    every experiment (0.15 s each), and the executor starts one such process per step.
    """
    import yaml
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    root = Path(conf or conf_dir()).resolve()
    where = Path(conf or conf_dir()) / f"{name}.yaml"
    kept = composed_cache(root, name, overrides)
    cfg = kept.read()
    if cfg is not None:
        return cfg
    try:
        with initialize_config_dir(config_dir=str(root), job_name="dexbev"):
            cfg = compose(config_name=name, overrides=list(overrides))
    except yaml.YAMLError as err:  # the mark in the message names the file that is broken (this one or one it includes)
        raise ValueError(f"{where}: invalid YAML: {' '.join(str(err).split())}") from err
    except (HydraException, OmegaConfBaseException) as err:
        raise ValueError(f"{where}: the config does not compose: {' '.join(str(err).split())}") from err
    kept.write(cfg)
    OmegaConf.set_readonly(cfg, True)
    return cfg


class ComposedConfig:
    """One composition kept as YAML (interpolations unresolved, as Hydra returns it) under the user cache
    (``dexbev.io.user_cache_dir``), named by a hash of the config's name, the overrides, Hydra's and OmegaConf's
    versions and every file of the config directory (path, size, modification time): any edit composes afresh."""

    def __init__(self, path: Path):
        self.path = path

    def read(self) -> DictConfig | None:
        try:
            data = json.loads(self.path.read_text())
            cfg = OmegaConf.create(data["yaml"])
        except (OSError, ValueError, KeyError, TypeError):
            return None  # missing, or damaged: composed again
        OmegaConf.set_struct(cfg, bool(data.get("struct")))
        OmegaConf.set_readonly(cfg, True)
        return cfg

    def write(self, cfg: DictConfig) -> None:
        from dexbev.io import atomic_path

        text = json.dumps({"yaml": OmegaConf.to_yaml(cfg), "struct": bool(OmegaConf.is_struct(cfg))})
        try:
            with atomic_path(self.path) as tmp:
                tmp.write_text(text)
        except OSError:
            pass  # a read-only cache: compose every time


def conf_files(root: Path | None = None) -> list[tuple[str, str]]:
    """Every config file of a config directory (default ``conf_dir()``) with a hash of its bytes: what changes when
    any config is edited, added or removed (contents, not times: two edits within a clock tick differ too)."""
    import hashlib

    root = Path(root or conf_dir())
    return sorted((str(p.relative_to(root)), hashlib.sha1(p.read_bytes()).hexdigest()) for p in root.rglob("*.yaml"))


def composed_cache(root: Path, name: str, overrides: Sequence[str]) -> ComposedConfig:
    import hashlib
    from importlib.metadata import version

    from dexbev.io import user_cache_dir

    stamp = [name, list(overrides), str(root), version("hydra-core"), version("omegaconf"), conf_files(root)]
    key = hashlib.sha256(json.dumps(stamp).encode()).hexdigest()[:24]
    return ComposedConfig(user_cache_dir("configs") / f"{key}.json")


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


#: Experiments kept for their record (checkpoints, results and the commands that made them), out of the live graph:
#: ``conf/archive/experiment/``. They load by name like the live ones.
ARCHIVE = "archive/experiment"


def experiment_names(conf: Path | None = None, archived: bool = False) -> list[str]:
    """The live experiments (``conf/experiment/``), and with ``archived`` the archive's too."""
    return sorted(config_names("experiment", conf) + (config_names(ARCHIVE, conf) if archived else []))


def load_experiment_config(name: str, overrides: Sequence[str] = (), conf: Path | None = None) -> DictConfig:
    """Compose ``conf/experiment/<name>.yaml``, or an archived one (``conf/archive/experiment/``), with its model,
    train and eval groups."""
    check_name(name, "experiment")
    archived = name in config_names(ARCHIVE, conf) and name not in config_names("experiment", conf)
    group = ARCHIVE if archived else "experiment"
    cfg = load_named_config(group, name, overrides, conf)
    where = str(Path(conf or conf_dir()) / group / f"{name}.yaml")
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


#: The flow's starting-noise scale at evaluation and deployment (a sampling temperature: 1 as trained, 0
#: deterministic), chosen on tuning seeds (run 6 in docs/results/2026-12-16_lift-result-runs-1-6.md).
NOISE_SCALE = 0.5


def _typed(cls, section: DictConfig | dict | None, where: str):
    """``cls`` from a config section, every key one of its fields (a misspelt key is an error, not a default)."""
    import dataclasses

    data = OmegaConf.to_container(section, resolve=True) if isinstance(section, DictConfig) else dict(section or {})
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}; known: {sorted(fields)}")
    missing = sorted(
        f.name
        for f in dataclasses.fields(cls)
        if f.name not in data and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    )
    if missing:
        raise ValueError(f"{where}: missing {missing}")
    return cls(**data)


@dataclass(frozen=True)
class TrainConfig:
    """An experiment's ``train`` section (``conf/train/*.yaml``), every default here. The flow family reads all of
    it; a LeRobot policy takes its optimiser and schedule from its own presets."""

    steps: int
    batch_size: int
    lr: float | None = None  # the flow family needs one; LeRobot's presets set their own
    weight_decay: float = 0.0
    warmup_steps: int | None = None  # linear warmup, then cosine decay to 0; None: min(500, steps // 10)
    ema_decay: float = 0.999  # the checkpoint holds the exponential moving average of the weights
    augment: dict = field(default_factory=dict)  # dexbev.policies.flow.augment
    seed: int = 0
    workers: int = 0  # DataLoader worker processes (0: in the training process)
    nproc_per_node: int = 1  # > 1: `torchrun --nproc-per-node N -m dexbev.train` (DDP), batch_size split over them
    max_minutes: float | None = None  # a CPU-time budget; the schedule shortens itself to fit it
    checkpoint_every: int = 200  # steps between resume states (<out>/resume.pt); 0: none
    log_images_every: int = 1000  # steps between BEV inputs logged to wandb; 0: none
    init_checkpoint: str | None = None  # fine-tune from this checkpoint (repo-relative path)

    @classmethod
    def of(cls, exp: DictConfig) -> TrainConfig:
        return _typed(cls, exp.get("train"), f"experiment {exp.get('name')!r}: train")

    def flow_lr(self) -> float:
        if self.lr is None:
            raise ValueError("train.lr: the flow family's AdamW needs a peak learning rate")
        return float(self.lr)

    def batch_per_process(self, world: int) -> int:
        """``batch_size`` is one step's batch over every data-parallel process, so ``nproc_per_node`` changes where a
        step runs, not the schedule (it is no part of a run's key): each of ``world`` processes takes its share."""
        if self.batch_size % world:
            raise ValueError(f"train.batch_size {self.batch_size} does not split over {world} processes")
        return self.batch_size // world

    @property
    def warmup(self) -> int:
        return min(500, self.steps // 10) if self.warmup_steps is None else int(self.warmup_steps)


@dataclass(frozen=True)
class EvalConfig:
    """An experiment's ``eval`` section (``conf/eval/*.yaml``), every default here: the cells (``task`` with
    ``robots``, robot -> dataset; or ``tasks``, task -> robot -> dataset), the episodes, and how the policy is
    driven."""

    episodes: int
    task: str | None = None
    robots: dict | None = None
    tasks: dict | None = None
    seed: int = 1000  # the first evaluation seed (dexbev.protocol.EVALUATION)
    replan_steps: int = 8  # control steps executed from each chunk before replanning
    noise_scale: float = NOISE_SCALE
    workers: int = 1  # episodes run in this many processes (one per core)
    control: dict | None = None  # ChunkTracker overrides (dexbev.policies.control)

    @classmethod
    def of(cls, exp: DictConfig) -> EvalConfig:
        ev = _typed(cls, exp.get("eval"), f"experiment {exp.get('name')!r}: eval")
        if (ev.tasks is None) == (ev.task is None or ev.robots is None):
            raise ValueError(f"experiment {exp.get('name')!r}: eval needs either task and robots, or tasks")
        return ev

    def cells(self) -> list[tuple[str, str, str]]:
        """(task, robot, dataset) of every cell."""
        if self.tasks:
            return [(str(t), str(r), str(d)) for t, robots in self.tasks.items() for r, d in robots.items()]
        return [(str(self.task), str(r), str(d)) for r, d in self.robots.items()]
