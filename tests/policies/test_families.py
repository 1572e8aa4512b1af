"""The policy-family registry: a family looked up by name, by a model config and by a checkpoint (committed ones,
written before checkpoints named their family, included); and a new family added the way a baseline would be, one
class, one registration and one model config, trained, restored and evaluated through the project's own drivers."""

from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from dexbev import policies
from dexbev.paths import DatasetPaths
from dexbev.policies import ControlSettings, family, family_for, family_of
from dexbev.policies.checkpoint import read_checkpoint, write_checkpoint

CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"
COMMITTED = sorted(p for p in CHECKPOINTS.rglob("*.pt") if p.name != "resume.pt")  # a resume state is no policy


def test_families_are_found_by_name_and_by_model_config():
    assert family("flow").name == "flow" and family("lerobot").name == "lerobot"
    assert family_for(OmegaConf.create({"encoder": "dexbev"})) is family("flow")  # names none: the default
    assert family_for(OmegaConf.create({"family": "lerobot", "type": "lerobot_act"})) is family("lerobot")
    with pytest.raises(ValueError, match=r"model.family: no policy family 'jax'; known: \['flow', 'lerobot'\]"):
        family_for(OmegaConf.create({"family": "jax"}))


@pytest.mark.parametrize("path", COMMITTED, ids=[str(p.relative_to(CHECKPOINTS)) for p in COMMITTED])
def test_a_committed_checkpoint_belongs_to_exactly_one_family(path):
    state = read_checkpoint(path)
    owners = [name for name in policies.FAMILIES if family(name).recognises(state)]
    expected = "lerobot" if "_lerobot_" in str(state["experiment"]) else "flow"  # result_lerobot_*, suite_lerobot_*
    assert owners == [expected]
    assert family_of(state).name == expected
    assert state.get("family", expected) == expected  # older ones name none: recognised, not rewritten


def test_a_flow_checkpoint_records_its_family(tmp_path):
    from dexbev.policies.flow.checkpoint import flow_policy, save_checkpoint

    state = read_checkpoint(CHECKPOINTS / "result_dexbev" / "checkpoint.pt")
    model = flow_policy(state)
    record = {
        k: v for k, v in state.items() if k not in ("state_dict", "policy", "family")
    }  # save_checkpoint writes it
    save_checkpoint(tmp_path / "checkpoint.pt", model.state_dict(), model.cfg, **record)
    again = read_checkpoint(tmp_path / "checkpoint.pt")
    assert again["family"] == "flow" and family_of(again) is family("flow")
    for key, weights in state["state_dict"].items():
        assert torch.equal(again["state_dict"][key], weights)
    with pytest.raises(ValueError, match="is not a flow policy's"):
        flow_policy({**again, "family": "lerobot"})


class MeanAction:
    """A toy baseline: the demos' mean action, stepped as it is. ``PolicyFamily`` in full."""

    name = "mean_action"

    def train(self, exp, datasets, out_dir, progress=True, wandb_run=None) -> dict:
        from dexbev.data.store import EpisodeStore

        episodes = [ep for d in datasets for ep in EpisodeStore(d.aligned)]
        actions = np.concatenate([ep.action for ep in episodes])
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        checkpoint = write_checkpoint(
            out / "checkpoint.pt",
            self.name,
            mean=torch.from_numpy(actions.mean(0)),
            experiment=str(exp.name),
            tasks=sorted({t for ep in episodes for t in ep.tasks}),
            steps=0,
        )
        return {"checkpoint": str(checkpoint), "losses": [], "final_loss": 0.0, "samples": len(actions)}

    def controller(self, state, env, settings):
        return MeanController(self.load(state))

    def load(self, state):
        return state["mean"].numpy()

    def deploy(self, checkpoint, robot, **options):
        return MeanController(self.load(read_checkpoint(checkpoint)))

    def check_restore(self, state, exp) -> None:
        pass

    def recognises(self, state) -> bool:
        return False


class MeanController:
    needs_images = False

    def __init__(self, action):
        self.action = action

    def reset(self, seed):
        pass

    def act(self, obs):
        return self.action[None]


@pytest.fixture
def mean_action(monkeypatch):
    monkeypatch.setattr(policies, "_registered", dict(policies._registered))
    return policies.register(MeanAction())


def test_a_new_family_trains_and_evaluates_through_the_drivers(mean_action, sim_storage, tmp_path):
    from dexbev.data.store import EpisodeStore
    from dexbev.evaluation.runner import EvalJob, job_controller, run_episodes
    from dexbev.train import train_experiment

    storage, _ = sim_storage
    exp = OmegaConf.create({"name": "toy_mean", "model": {"family": "mean_action"}, "train": {}})
    data = DatasetPaths(storage, "sim_lift_panda")
    done = train_experiment(exp, [data], tmp_path / "run", progress=False)
    state = read_checkpoint(done["checkpoint"])
    assert state["family"] == "mean_action" and family_of(state) is mean_action
    expected = np.concatenate([ep.action for ep in EpisodeStore(data.aligned)]).mean(0)
    np.testing.assert_allclose(state["mean"].numpy(), expected)
    assert done["samples"] == EpisodeStore(data.aligned).info.n_frames

    job = EvalJob(done["checkpoint"], "lift", "panda", "official", (3,), {"frame": "robot_base"}, (64, 64))
    rows = run_episodes(job)
    assert [(r["seed"], r["success"]) for r in rows] == [(3, False)]  # the mean action does not lift the cube
    assert rows[0]["steps"] > 0
    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda", image_size=(64, 64)) as env:
        controller = job_controller(job, state, env)
        settings = ControlSettings(job.bev, job.replan_steps, job.control, job.noise_scale)
        np.testing.assert_array_equal(controller.act({}), mean_action.controller(state, env, settings).act({}))
    del policies._registered["mean_action"]  # a checkpoint of a family this process does not know
    with pytest.raises(ValueError, match=r"checkpoint of 'toy_mean': no policy family 'mean_action'; known"):
        family_of(state)
