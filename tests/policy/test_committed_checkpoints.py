"""The checkpoints committed under checkpoints/ still belong to the configs that name them: each one's `key` is
the resume key today's experiment config and dataset configs give (so `training_run` reuses it instead of
training again, as checkpoints/README.md promises), and its weights load into the policy its config builds."""

from pathlib import Path

import pytest
import torch

from dexbev.config import load_experiment_config
from dexbev.data.checks import load_dataset_config
from dexbev.data.stages import aligned_hash, dataset_version, raw_hash
from dexbev.policy.checkpoint import load_policy
from dexbev.train import resume_key

CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"


def _cache_index(dataset: str) -> dict:
    """The hashes a cache's index records, from the configs alone (no cache is built)."""
    cfg = load_dataset_config(dataset)
    return {"config_hash": dataset_version(cfg), "aligned_hash": aligned_hash(cfg, raw_hash(cfg))}


@pytest.mark.parametrize("experiment", ["result_dexbev", "result_dexbev_bev", "result_ablation_2d", "result_state"])
def test_a_committed_checkpoint_has_the_key_of_its_experiment_today(experiment):
    folder = CHECKPOINTS / experiment
    path = folder / "checkpoint.pt" if folder.is_dir() else CHECKPOINTS / f"{experiment}.pt"
    exp = load_experiment_config(experiment)
    saved = torch.load(path, map_location="cpu", weights_only=True)
    assert saved["key"] == resume_key(exp, [_cache_index(d) for d in exp.datasets]), (
        f"{path} was trained with another model, training or data config than conf/experiment/{experiment}.yaml "
        "gives today: retrain it (checkpoints/README.md) or restore the config"
    )
    lineage = [{k: c[k] for k in ("config_hash", "aligned_hash")} for c in saved["caches"]]
    assert lineage == [_cache_index(d) for d in exp.datasets]
    load_policy(path)  # a strict state-dict load into the architecture the checkpoint's own config builds
