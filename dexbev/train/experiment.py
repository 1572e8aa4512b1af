"""One experiment's training, whichever policy it names: the flow policy on the BEV caches (``dexbev.train.loop``),
or a LeRobot baseline on the aligned stores (``dexbev.train.lerobot_loop``)."""

from __future__ import annotations

import os
from pathlib import Path

from omegaconf import DictConfig

from dexbev.paths import DatasetPaths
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
