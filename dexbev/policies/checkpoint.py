"""Checkpoints: the one file format between training and everything that runs a policy.

A checkpoint is a plain dict of tensors, numbers and strings, so ``torch.load(..., weights_only=True)`` reads it
safely. ``family`` names the policy family that wrote it (``dexbev.policies``); the family's own entries (the flow
policy's ``state_dict`` and ``policy`` config, a LeRobot policy's ``lerobot``) and the run's record (experiment,
steps, tasks, the data it was trained on, its resume ``key``) sit beside it. Checkpoints written before the family
was recorded are recognised by their family (``PolicyFamily.recognises``).
"""

from __future__ import annotations

from pathlib import Path

import torch

from dexbev.io import atomic_path


def write_checkpoint(path: str | Path, family: str, **entries) -> Path:
    """Write a checkpoint of ``family`` atomically (a temp file, then a rename)."""
    with atomic_path(Path(path)) as tmp:
        torch.save({"family": str(family), **entries}, tmp)
    return Path(path)


def read_checkpoint(checkpoint: str | Path) -> dict:
    """A checkpoint's whole dict (safe loading: ``weights_only=True``)."""
    return torch.load(checkpoint, map_location="cpu", weights_only=True)
