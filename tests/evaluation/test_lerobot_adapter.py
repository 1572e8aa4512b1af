"""LeRobot's baselines in the benchmark: the adapter's inputs and actions against the demos they were trained on,
training, saving and loading, and the graph's training_run / sim_evaluation assets with a baseline."""

from collections import deque

import numpy as np
import pytest
import torch

from dexbev.config import load_experiment_config
from dexbev.data.store import EpisodeStore
from dexbev.policies.lerobot.configuration import STATE_KEY, baseline_config, image_key, make_processors
from dexbev.policies.lerobot.controller import LeRobotController
from dexbev.policies.lerobot.training import training_dataset
from dexbev.sim.benchmark import BenchmarkEnv, rollout

SMALL = ["datasets=[sim_lift_panda]"]


class ReplayPolicy:
    """Stands in for the trained network (the one part that cannot reproduce a demo): it hands out the demo's own
    actions, normalised by LeRobot's pre-processor as training saw them, ``chunk`` at a time through an action
    queue like ACT's, and keeps the (normalised) batch of every query."""

    def __init__(self, config, actions: list[torch.Tensor], chunk: int):
        self.config, self.actions, self.chunk = config, actions, chunk
        self._action_queue: deque = deque()
        self.queries: list[tuple[int, dict]] = []
        self.t = 0

    def reset(self):
        self._action_queue.clear()
        self.queries, self.t = [], 0

    def select_action(self, batch: dict) -> torch.Tensor:
        if not self._action_queue:
            self.queries.append((self.t, batch))
            self._action_queue.extend(self.actions[self.t : self.t + self.chunk])
        self.t += 1
        return self._action_queue.popleft()


@pytest.fixture(scope="module")
def exported(sim_storage, tmp_path_factory):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    storage, _ = sim_storage
    store = EpisodeStore(storage / "aligned" / "sim_lift_panda")
    exp = load_experiment_config("result_lerobot_act", SMALL)
    repo_id, root, meta, _ = training_dataset(exp, [store], tmp_path_factory.mktemp("lerobot"))
    return exp, store, meta, LeRobotDataset(repo_id, root=root)


def test_replaying_a_demo_through_the_adapter_succeeds_on_the_demos_inputs(exported):
    exp, store, meta, ds = exported
    assert meta.features["action"]["shape"] == (7,)  # robosuite's OSC delta, as the demos recorded it
    config = baseline_config(dict(exp.model), meta.features)
    pre, post = make_processors(config, meta.stats)
    episode = store.read(0)
    frames = [ds[i] for i in range(episode.n_frames)]  # episode 0 comes first in the export
    np.testing.assert_array_equal(torch.stack([f["action"] for f in frames]).numpy(), episode.action.astype(np.float32))
    normalised = [pre(dict(f))["action"] for f in frames]
    replay, seen = ReplayPolicy(config, normalised, chunk=10), []

    def preprocessor(batch):  # LeRobot's, keeping what the adapter handed it
        seen.append(batch)
        return pre(batch)

    record = {"cameras": list(exp.model.cameras), "image_size": list(exp.model.image_size), "tasks": ["lift"]}
    with BenchmarkEnv("lift", "panda") as env:
        controller = LeRobotController(replay, preprocessor, post, record, env.robot, store.info.bev)
        result = rollout(controller, "lift", "panda", "camera+layout", int(episode.meta["seed"]), env=env)
    assert result.success, result
    # Every query saw the demo's frame at that step: the state in the same BEV frame and units (metres; the replay
    # of float32 actions drifts by < 1 mm), the images as the export resized them.
    assert [t for t, _ in replay.queries] == list(range(0, result.steps, 10))
    for t, _ in replay.queries:
        np.testing.assert_allclose(seen[t][STATE_KEY].numpy(), frames[t][STATE_KEY].numpy(), atol=2e-3)
        for cam in exp.model.cameras:
            diff = (seen[t][image_key(cam)] - frames[t][image_key(cam)]).abs()
            assert diff.mean() < 2 / 255 and seen[t][image_key(cam)].shape == (3, 96, 96), (t, cam, diff.mean())
