"""Data-parallel training under torchrun (2 CPU processes, gloo), of either family: `train.nproc_per_node`."""

import json
from types import SimpleNamespace

import pytest
import torch

from dexbev.policies.flow.checkpoint import load_policy
from dexbev.train import train_distributed

ONE_DATASET = ["datasets=[sim_lift_panda]"]


@pytest.mark.slow
def test_torchrun_two_processes_write_one_checkpoint(sim_storage, tmp_path):
    storage, _ = sim_storage
    out = tmp_path / "ddp"
    # suite_dexbev's model leaves parameters idle on one Lift dataset (the vertex-spectrum MLPs, the task embedding)
    result = train_distributed(
        "suite_dexbev", [*ONE_DATASET, "train.steps=6", "train.batch_size=8"], storage, out, nproc=2
    )
    assert result["world_size"] == 2 and len(result["losses"]) == 6
    assert result["samples_per_step"] == 8  # the step's batch, split over the processes
    model, state = load_policy(out / "checkpoint.pt")
    assert state["steps"] == 6 and all(torch.isfinite(p).all() for p in model.parameters())
    assert json.loads((out / "result.json").read_text())["world_size"] == 2


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["suite_dexbev", "result_lerobot_act"])
def test_both_processes_stop_at_the_stop_time_at_one_resume_state(
    experiment, sim_storage, tmp_path, monkeypatch, capfd
):
    """Past the stop time both processes stop after the same step's resume state (neither is left waiting in a
    gradient exchange), the launcher raises `TrainingCutOff` (the processes print nothing of it: the launcher's
    caller says it once), and the same command resumes there."""
    from dexbev.policies.runs import STOP_AT_ENV, TrainingCutOff

    storage, _ = sim_storage
    out = tmp_path / "cut"
    overrides = [*ONE_DATASET, "train.steps=6", "train.batch_size=4", "train.checkpoint_every=2"]
    overrides += ["train.max_minutes=null"] if "lerobot" in experiment else []
    monkeypatch.setenv(STOP_AT_ENV, "946684800")  # 2000-01-01: long past
    with pytest.raises(TrainingCutOff, match="after 2 of 6 steps"):
        train_distributed(experiment, overrides, storage, out, nproc=2)
    assert "cut off at its stop time" not in capfd.readouterr().err
    assert len(torch.load(out / "resume.pt", weights_only=True)["losses"]) == 2
    monkeypatch.delenv(STOP_AT_ENV)
    result = train_distributed(experiment, overrides, storage, out, nproc=2)
    if experiment == "suite_dexbev":  # the flow policy's record says where it resumed
        assert result["resumed_from"] == 2
    assert len(result["losses"]) == 6 and not (out / "resume.pt").exists()


@pytest.mark.slow
def test_a_lerobot_baseline_trains_under_torchrun(sim_storage, tmp_path):
    from lerobot.policies.factory import get_policy_class

    storage, _ = sim_storage
    out = tmp_path / "act"
    overrides = [*ONE_DATASET, "train.steps=3", "train.batch_size=4", "train.max_minutes=null"]
    result = train_distributed("result_lerobot_act", overrides, storage, out, nproc=2)
    assert result["world_size"] == 2 and result["samples_per_step"] == 4 and len(result["losses"]) == 3
    assert all(loss > 0 for loss in result["losses"])
    policy = get_policy_class("act").from_pretrained(out / "pretrained_model")  # LeRobot's own loader
    assert policy.config.chunk_size > 0 and not (out / "resume.pt").exists()


class _Frames(torch.utils.data.Dataset):
    """Frame indices of two episodes of 10 and 15 frames, as LeRobot's metadata gives them."""

    meta = SimpleNamespace(episodes={"dataset_from_index": [0, 10], "dataset_to_index": [10, 25]})

    def __len__(self):
        return 25

    def __getitem__(self, i):
        return i


@pytest.mark.parametrize("config", [SimpleNamespace(drop_n_last_frames=3), SimpleNamespace()])
def test_each_process_takes_its_share_of_one_epochs_order(config):
    from lerobot.datasets.sampler import EpisodeAwareSampler

    from dexbev.policies.lerobot.training import _loader

    def order(rank, world):
        loader = _loader(_Frames(), config, 1, 7, EpisodeAwareSampler, rank, world)
        return [int(b) for b in torch.cat(list(loader))]

    alone = order(0, 1)
    if hasattr(config, "drop_n_last_frames"):  # LeRobot's sampler: each episode without its last 3 frames
        assert sorted(alone) == [*range(0, 7), *range(10, 22)]
    else:
        assert sorted(alone) == list(range(25))
    ranks = [order(0, 2), order(1, 2)]
    assert len(ranks[0]) == len(ranks[1]) == len(alone) // 2
    assert not set(ranks[0]) & set(ranks[1]) and set(ranks[0] + ranks[1]) <= set(alone)
    if hasattr(config, "drop_n_last_frames"):  # LeRobot's own order, the same in every process, shared out
        assert sorted(ranks[0] + ranks[1]) == sorted(alone[: len(alone) // 2 * 2])


def test_a_time_budget_is_refused_under_torchrun(monkeypatch):
    from omegaconf import OmegaConf

    from dexbev.policies.runs import process_group

    monkeypatch.setenv("WORLD_SIZE", "2")
    exp = OmegaConf.create({"name": "act_ddp", "train": {"steps": 10, "batch_size": 4, "max_minutes": 5}})
    with pytest.raises(ValueError, match="act_ddp.*max_minutes under torchrun"):
        process_group(exp)
