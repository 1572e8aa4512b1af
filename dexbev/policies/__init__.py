"""Policy families: each one folder (``dexbev/policies/<family>/``) with its config, model, training step,
closed-loop controller and deployment loader, behind one registry.

A model config names its family (``conf/model/*.yaml``: ``family: flow``); a checkpoint records the family that
wrote it (``checkpoint.py``). Training, evaluation and serving look the family up here and never inspect what is
inside a checkpoint:

    from dexbev.policies import family_for, family_of
    family_for(exp.model).train(exp, datasets, out_dir)     # dexbev.train
    family_of(state).controller(state, env, settings)       # dexbev.evaluation
    family_of(state).deploy(checkpoint, robot, ...)         # dexbev.serve, ``load``

Adding a family is one folder whose ``__init__`` defines ``FAMILY`` (a ``PolicyFamily``), one line in
``FAMILIES`` and one model config (docs/policy.md, "Adding a policy family").
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

#: Family name -> the module whose ``FAMILY`` implements it (imported when first looked up, so importing the
#: registry loads neither torch models nor LeRobot).
FAMILIES = {"flow": "dexbev.policies.flow", "lerobot": "dexbev.policies.lerobot"}
#: The family of a model config that names none: the paper's policy.
DEFAULT_FAMILY = "flow"
_registered: dict[str, PolicyFamily] = {}


@dataclass(frozen=True)
class ControlSettings:
    """How the evaluation drives a policy: the dataset's BEV frame (``frame``, ``roi`` and the raster's keys), how
    often it replans, the chunk tracker's overrides and the flow's starting-noise scale. A family reads what it
    needs."""

    bev: dict
    replan_steps: int
    control: dict | None
    noise_scale: float


@runtime_checkable
class PolicyFamily(Protocol):
    """What a family provides. ``state`` is a checkpoint's dict (``read_checkpoint``)."""

    name: str

    def train(self, exp, datasets: list, out_dir: str | Path, progress: bool = True, wandb_run=None) -> dict:
        """Train experiment ``exp`` on its datasets' stages (``DatasetPaths``); returns the run's result
        (``checkpoint``, ``losses``, ``final_loss``, ``seconds``, ``samples``, ``steps``, ``tasks``)."""

    def controller(self, state: dict, env, settings: ControlSettings) -> Any:
        """The closed-loop policy for ``rollout`` in the benchmark ``env``: ``reset(seed)``, ``act(obs)``,
        ``needs_images``."""

    def load(self, state: dict) -> Any:
        """The trained policy itself, in eval mode: a strict load of the checkpoint's weights."""

    def deploy(self, checkpoint: str | Path, robot: str, **options) -> Any:
        """The checkpoint on a robot, with ``act(observation)`` (docs/deploy.md)."""

    def check_restore(self, state: dict, exp) -> None:
        """Raise if a committed run's checkpoint is not what experiment ``exp``'s model would train."""

    def recognises(self, state: dict) -> bool:
        """Whether a checkpoint written before checkpoints recorded their family is this family's."""


def register(family: PolicyFamily) -> PolicyFamily:
    """Make ``family`` known by its name for this process (a family outside the project, or a test's)."""
    if not isinstance(family, PolicyFamily):
        raise TypeError(f"{family!r} does not implement PolicyFamily")
    _registered[family.name] = family
    return family


def family(name: str) -> PolicyFamily:
    """The family called ``name``."""
    if name not in _registered:
        if name not in FAMILIES:
            raise KeyError(f"no policy family {name!r}; known: {sorted({*FAMILIES, *_registered})}")
        register(importlib.import_module(FAMILIES[name]).FAMILY)
    return _registered[name]


def family_for(model_cfg) -> PolicyFamily:
    """The family that trains a model config (its ``family``; ``DEFAULT_FAMILY`` if it names none)."""
    name = model_cfg.get("family") or DEFAULT_FAMILY
    try:
        return family(str(name))
    except KeyError as err:
        raise ValueError(f"model.family: {err.args[0]}") from None


def family_of(state: dict) -> PolicyFamily:
    """The family of a checkpoint's dict: the one it records, or for an older checkpoint the one that recognises
    it."""
    if "family" in state:
        try:
            return family(str(state["family"]))
        except KeyError as err:
            raise ValueError(f"checkpoint of {state.get('experiment')!r}: {err.args[0]}") from None
    for name in FAMILIES:
        if family(name).recognises(state):
            return family(name)
    raise ValueError(f"checkpoint of {state.get('experiment')!r}: no policy family recognises it")


def load(checkpoint: str | Path, robot: str, **options):
    """A checkpoint on ``robot``, ready to ``act(observation)`` (docs/deploy.md): its family's deployment. For the
    flow family: ``T_world_bev``, ``seed``, ``noise_scale`` (``dexbev.policies.flow.deployed``)."""
    from dexbev.policies.checkpoint import read_checkpoint

    return family_of(read_checkpoint(checkpoint)).deploy(checkpoint, robot, **options)


__all__ = [
    "DEFAULT_FAMILY",
    "FAMILIES",
    "ControlSettings",
    "PolicyFamily",
    "family",
    "family_for",
    "family_of",
    "load",
    "register",
]
