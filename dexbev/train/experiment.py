"""One experiment's training, whichever policy it names: the flow policy on the BEV caches (``dexbev.train.loop``),
or a LeRobot baseline on the aligned stores (``dexbev.train.lerobot_loop``)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from omegaconf import DictConfig

from dexbev.io import atomic_path, file_sha256
from dexbev.paths import DatasetPaths, project_path
from dexbev.policy.checkpoint import read_checkpoint
from dexbev.policy.lerobot_baselines import is_baseline
from dexbev.train.lerobot_loop import train_baseline
from dexbev.train.loop import train
from dexbev.train.resume import one_training_at_a_time


def train_experiment(
    exp: DictConfig, datasets: list[DatasetPaths], out_dir: str | Path, progress: bool = True, wandb_run=None
) -> dict:
    """Train ``exp`` on its datasets' stages; returns ``{checkpoint, losses, final_loss, seconds, samples, ...}``.
    One process trains in ``out_dir`` at a time (``one_training_at_a_time``)."""
    with one_training_at_a_time(out_dir, int(os.environ.get("RANK", 0))):
        if is_baseline(exp.model):
            aligned = [d.aligned for d in datasets]
            return train_baseline(exp, aligned, datasets[0].storage, out_dir, progress, wandb_run)
        return train(exp, [d.cache for d in datasets], out_dir, progress, wandb_run)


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
    if state.get("lerobot") is None and exp.model.get("cameras") is not None:
        trained = list(state["policy"].get("cameras") or [])
        if trained != list(exp.model.cameras):
            raise ValueError(
                f"experiment {exp.name!r}: {source}/checkpoint.pt was trained on cameras {trained}, "
                f"the experiment's model reads {list(exp.model.cameras)}"
            )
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
