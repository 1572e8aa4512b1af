"""LeRobot's ACT and Diffusion Policy in the benchmark: a benchmark observation turned into the LeRobot batch
the policy was trained on (``dexbev.policies.lerobot.training``), and its actions stepped as they are.

The batch is what the exported LeRobot dataset holds per frame: ``observation.state`` (the 20-D proprioception in
the BEV frame of the robot's dataset), ``observation.images.<camera>`` (area-resized to the model's image size, as
the export resized them, float CHW in [0, 1] as ``LeRobotDataset`` returns them) and, for multi-task
checkpoints, ``observation.environment_state`` (the instruction's one-hot). LeRobot's pre-processor normalises
it, the policy's own ``select_action`` keeps its observation and action queues, and LeRobot's post-processor
un-normalises the action: robosuite's OSC delta, which is what the demos recorded, applied to the environment
directly.

Images are rendered only for the observations the policy's queues will use: the observation before a new chunk
is predicted, and the ``n_obs_steps - 1`` before it (Diffusion Policy reads two). The others carry the last
rendered images, which ``select_action`` drops from its queue before they are read.
"""

from __future__ import annotations

import numpy as np
import torch

from dexbev.data.cache import view_sample
from dexbev.geometry import invert_transform
from dexbev.policies.frames import bev_frame, bev_proprio, start_episode
from dexbev.policies.lerobot.configuration import STATE_KEY, TASK_KEY, image_key, load_baseline


class LeRobotController:
    """A policy for ``rollout``: one robosuite action per ``act``, from a LeRobot policy's ``select_action``."""

    def __init__(self, policy, preprocessor, postprocessor, record: dict, robot, bev: dict):
        """``record``: the checkpoint's ``cameras``, ``image_size`` and ``tasks``; ``bev``: the dataset's BEV frame."""
        self.policy, self.preprocessor, self.postprocessor = policy, preprocessor, postprocessor
        self.robot, self.T_world_bev_of = robot, bev_frame(bev)
        self.cameras, self.image_size = list(record["cameras"]), tuple(record["image_size"])
        self.tasks = list(record["tasks"])
        self.multi_task = TASK_KEY in self.policy.config.input_features
        self.n_obs_steps = int(getattr(self.policy.config, "n_obs_steps", 1))
        self._images: dict[str, torch.Tensor] = {}

    @classmethod
    def from_checkpoint(cls, state: dict, robot, bev: dict) -> LeRobotController:
        return cls(*load_baseline(state["lerobot"]), state, robot, bev)

    def reset(self, seed: int):
        """Empty the policy's queues; each episode samples (Diffusion Policy's noise) from its own seed."""
        self.policy.reset()
        torch.manual_seed(int(seed))
        self._images = {}
        start_episode(self.T_world_bev_of)

    def _pending(self) -> int:
        """Actions left in the policy's queue: the next observation is read when fewer than ``n_obs_steps``."""
        queues = getattr(self.policy, "_queues", None)
        if queues is not None:  # Diffusion Policy
            return len(queues["action"])
        return len(self.policy._action_queue)  # ACT

    @property
    def needs_images(self) -> bool:
        return self._pending() < self.n_obs_steps

    def batch(self, obs: dict) -> dict:
        """The LeRobot frame of a benchmark observation (no batch dimension, as the dataset yields it)."""
        T_bev_world = invert_transform(self.T_world_bev_of(obs))
        batch = {STATE_KEY: torch.from_numpy(bev_proprio(obs, self.robot, T_bev_world)).float()}
        if obs["images"]:
            for cam in self.cameras:
                K, T = obs["K"][cam], T_bev_world @ obs["T_world_cam"][cam]
                rgb = view_sample(obs["images"][cam], None, K, T, self.image_size)["rgb"]
                self._images[cam] = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float() / 255.0
        if set(self._images) != set(self.cameras):
            raise RuntimeError("LeRobotController: the first observation of an episode must carry camera images")
        batch.update({image_key(cam): self._images[cam] for cam in self.cameras})
        if self.multi_task:
            if obs["instruction"] not in self.tasks:
                raise ValueError(f"instruction {obs['instruction']!r} is none of the checkpoint's tasks {self.tasks}")
            batch[TASK_KEY] = torch.eye(len(self.tasks))[self.tasks.index(obs["instruction"])]
        return batch

    @torch.no_grad()
    def act(self, obs: dict) -> np.ndarray:
        action = self.policy.select_action(self.preprocessor(self.batch(obs)))
        return self.postprocessor(action).numpy().astype(np.float64).reshape(1, -1)
