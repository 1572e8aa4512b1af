"""One experiment's training, by the policy family its model names (``dexbev.policies``): the flow policy on the BEV
caches, a LeRobot baseline on the aligned stores; and a committed run restored instead of trained."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from omegaconf import DictConfig

from dexbev.io import atomic_path, file_sha256
from dexbev.paths import DatasetPaths, project_path
from dexbev.policies import family_for, family_of
from dexbev.policies.checkpoint import read_checkpoint
from dexbev.policies.runs import one_training_at_a_time


def train_experiment(
    exp: DictConfig, datasets: list[DatasetPaths], out_dir: str | Path, progress: bool = True, wandb_run=None
) -> dict:
    """Train ``exp`` on its datasets' stages; returns ``{checkpoint, losses, final_loss, seconds, samples, ...}``.
    One process trains in ``out_dir`` at a time (``one_training_at_a_time``)."""
    with one_training_at_a_time(out_dir, int(os.environ.get("RANK", 0))):
        return family_for(exp.model).train(exp, datasets, out_dir, progress, wandb_run)


#: The files of a finished run that a restore copies (``checkpoints/<experiment>/`` holds them).
RUN_FILES = ("checkpoint.pt", "result.json", "losses.json", "loss_curve.png")


def restore_run(exp: DictConfig, out_dir: str | Path) -> dict:
    """An experiment with ``restore_from: <folder>`` trains nothing: its committed run is copied into ``out_dir``
    (each file atomically) and returned like a finished training (``reused``, with ``restored_from`` and the
    checkpoint's sha256). Its policy must be the experiment's model: a restore never evaluates other weights."""
    source = project_path(str(exp.restore_from))
    missing = [f for f in RUN_FILES[:3] if not (source / f).is_file()]
    if missing:
        raise FileNotFoundError(f"experiment {exp.name!r}: restore_from {source} lacks {missing}")
    state = read_checkpoint(source / "checkpoint.pt")
    if family_of(state) is not family_for(exp.model):
        raise ValueError(
            f"experiment {exp.name!r}: {source}/checkpoint.pt is a {family_of(state).name} policy's, the experiment's "
            f"model is of the {family_for(exp.model).name} family"
        )
    try:
        family_of(state).check_restore(state, exp)
    except ValueError as err:
        raise ValueError(f"{source}/checkpoint.pt: {err}") from None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:
        if (source / name).is_file():
            with atomic_path(out_dir / name) as tmp:
                shutil.copyfile(source / name, tmp)
    done = json.loads((out_dir / "result.json").read_text())
    done.update(
        checkpoint=str(out_dir / "checkpoint.pt"),
        losses=json.loads((out_dir / "losses.json").read_text()),
        reused=True,
        restored_from=str(source),
        sha256=file_sha256(out_dir / "checkpoint.pt"),
    )
    return done
