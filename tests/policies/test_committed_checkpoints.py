"""The checkpoints committed under checkpoints/: those at the top level still belong to the configs that name
them (each one's `key` is the resume key today's experiment config and dataset configs give, so `training_run`
reuses it instead of training again, as checkpoints/README.md promises); every one, run 6's record included, loads
into the policy its own config builds."""

import json
from functools import partial
from pathlib import Path

import pytest
import torch

from dexbev.config import load_experiment_config
from dexbev.data import stages
from dexbev.data.checks import load_dataset_config
from dexbev.data.fingerprint import source_fingerprint
from dexbev.data.stages import aligned_hash, dataset_version, raw_hash, stores_config
from dexbev.policies import family_of
from dexbev.policies.lerobot.training import baseline_key
from dexbev.policies.runs import resume_key

CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"


def _checkpoint_files(folder: Path) -> list[Path]:
    """``<name>/checkpoint.pt`` and ``<name>.pt`` directly under ``folder``."""
    return sorted([*folder.glob("*/checkpoint.pt"), *folder.glob("*.pt")])


CURRENT = _checkpoint_files(CHECKPOINTS)


def _experiment(path: Path) -> str:
    return path.parent.name if path.name == "checkpoint.pt" else path.stem


#: Checkpoints trained on data today's generator and cache no longer write (checkpoints/orphaned.json says why).
ORPHANS = json.loads((CHECKPOINTS / "orphaned.json").read_text())
ORPHANED = ORPHANS["experiments"]


def _cache_index(dataset: str, before_issue_35: bool = False) -> dict:
    """The hashes a cache's index records, from the configs alone (no cache is built); with ``before_issue_35``,
    as they were before a sim dataset's hash covered the generator, the cache format was bumped and each dataset got
    its own block of demo seeds (issue 36; ``seeds_before``) and the result and suite datasets' frame followed the
    table (issue 37; ``bev_before``)."""
    seed = ORPHANS["seeds_before"].get(dataset) if before_issue_35 else None
    overrides = [] if seed is None else [f"source.seed={seed}"]
    if before_issue_35:  # and before issue 37's table frame
        overrides += ORPHANS["bev_before"].get(dataset, [])
    cfg = load_dataset_config(dataset, overrides)
    stores = stores_config(cfg)  # a *_head dataset's cache is built on its demos' dataset's aligned store
    files = source_fingerprint(cfg)
    if not before_issue_35:
        return {
            "config_hash": dataset_version(cfg, files),
            "aligned_hash": aligned_hash(stores, raw_hash(stores, files)),
        }
    files.pop("generator", None)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(stages, "CACHE_FORMAT", ORPHANS["cache_format_before"])
        return {
            "config_hash": dataset_version(cfg, files),
            "aligned_hash": aligned_hash(stores, raw_hash(stores, files)),
        }


def test_the_orphaned_list_names_committed_checkpoints():
    assert set(ORPHANED) <= {_experiment(p) for p in CURRENT}


def test_the_record_of_run_6_is_kept():
    assert {_experiment(p) for p in _checkpoint_files(CHECKPOINTS / "run6")} == {
        "result_dexbev",
        "result_dexbev_bev",
        "result_ablation_2d",
        "result_state",
    }


@pytest.mark.parametrize("path", CURRENT, ids=[_experiment(p) for p in CURRENT])
def test_a_current_checkpoint_has_the_key_of_its_experiment_today(path):
    experiment = _experiment(path)
    exp = load_experiment_config(experiment)
    saved = torch.load(path, map_location="cpu", weights_only=True)
    # An orphaned checkpoint must still match today's configs in everything but issue 35's changes.
    index = partial(_cache_index, before_issue_35=experiment in ORPHANED)
    if family_of(saved).name == "lerobot":  # LeRobot's ACT or Diffusion Policy: keyed on its aligned stores
        hashes = [index(d)["aligned_hash"] for d in exp.datasets]
        assert saved["key"] == baseline_key(exp, hashes), (
            f"{path} was trained with another model, training or data config than conf/experiment/{experiment}.yaml"
        )
        assert [d["config_hash"] for d in saved["datasets"]] == hashes
        return
    assert saved["key"] == resume_key(exp, [index(d) for d in exp.datasets]), (
        f"{path} was trained with another model, training or data config than conf/experiment/{experiment}.yaml "
        "gives today: retrain it (checkpoints/README.md) or restore the config"
    )
    lineage = [{k: c[k] for k in ("config_hash", "aligned_hash")} for c in saved["caches"]]
    assert lineage == [index(d) for d in exp.datasets]
    if experiment in ORPHANED:  # and today's data is another
        assert lineage != [_cache_index(d) for d in exp.datasets]


RECORDS = [p for folder in sorted(CHECKPOINTS.glob("run*")) for p in _checkpoint_files(folder)]


@pytest.mark.parametrize("path", _checkpoint_files(CHECKPOINTS) + RECORDS)
def test_every_committed_checkpoint_loads_into_the_architecture_of_its_own_config(path):
    saved = torch.load(path, map_location="cpu", weights_only=True)
    policy = family_of(saved).load(saved)  # a strict load into the architecture the checkpoint's own config builds
    if family_of(saved).name == "lerobot":  # its float16 weights into LeRobot's float32 policy
        assert all(p.dtype == torch.float32 for p in policy.parameters())
