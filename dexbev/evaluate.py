"""Closed-loop evaluation of a trained policy in the simulated benchmark: the library behind ``sim_evaluation``.

Each step the controller builds the BEV image from the simulator's RGB-D cameras in the BEV frame
of the robot's dataset (``eval.robots`` maps robot -> dataset), samples an action chunk (absolute
20-D TCP poses in that frame), and turns the first ``replan_steps`` targets into robosuite OSC
deltas the way the scripted experts do (a proportional step toward each target, in the world frame).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from scipy.spatial.transform import Rotation

from dexbev.align.frames import heading_frame, roi_frame
from dexbev.geometry import BevGrid, CameraView, bev_from_views, invert_transform, matrix_to_quat, rot6d_to_matrix
from dexbev.layout import ARM_DIM, pack_state
from dexbev.sim.benchmark import BenchmarkEnv, rollout

POSITION_GAIN, ROTATION_GAIN, ACTION_LIMIT = 10.0, 2.0, 0.6


class BevPolicyController:
    """``act(observation) -> (replan_steps, action_dim)`` robosuite actions from a ``BevFlowPolicy``."""

    needs_images = True

    def __init__(self, model, tasks: list[str], bev, robot, arm_order: list[str], replan_steps: int = 4):
        """``bev``: the dataset's BEV settings (frame, roi, extent, resolution, z range), as its aligned store records them."""
        self.model, self.tasks, self.robot, self.arm_order = model, tasks, robot, arm_order
        self.bev = OmegaConf.create(dict(bev))
        self.grid = BevGrid(float(self.bev.extent), int(self.bev.resolution), float(self.bev.z_min), float(self.bev.z_max))
        self.replan_steps = int(replan_steps)
        self.generator = torch.Generator().manual_seed(0)

    def reset(self, seed: int):
        self.generator = torch.Generator().manual_seed(int(seed))

    def T_world_bev(self, obs: dict) -> np.ndarray:
        if self.bev.frame == "robot_base":
            return heading_frame(obs["T_world_base"])
        if not isinstance(self.bev.get("roi"), DictConfig):
            raise ValueError(f"BEV frame roi_bottom_center needs an RoI {{center, size}}, got {self.bev.get('roi')!r}")
        return roi_frame(self.bev.roi)

    def act(self, obs: dict) -> np.ndarray:
        T_world_bev = self.T_world_bev(obs)
        T_bev_world = invert_transform(T_world_bev)
        views = [CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
                 for c in obs["images"]]
        bev = bev_from_views(views, self.grid)
        T_bev_tcp = np.stack([T_bev_world @ obs["T_world_base"] @ obs["T_base_tcp"][a] for a in self.robot.arm_names])
        g = np.array([obs["gripper"][a] for a in self.robot.arm_names])
        proprio, _ = pack_state(T_bev_tcp[:, :3, 3], matrix_to_quat(T_bev_tcp[:, :3, :3]), g)
        task = self.tasks.index(obs["instruction"]) if obs["instruction"] in self.tasks else 0
        chunk = self.model.sample(
            torch.from_numpy(bev.rgb[None]), torch.from_numpy(bev.height[None]), torch.from_numpy(proprio[None]).float(),
            torch.tensor([task]), generator=self.generator,
        )[0].numpy().astype(np.float64)
        actions = np.zeros((self.replan_steps, 7 * len(self.arm_order)))
        for i, arm in enumerate(self.arm_order):
            slot = self.robot.arm_names.index(arm) * ARM_DIM
            T_prev = T_world_bev @ T_bev_tcp[self.robot.arm_names.index(arm)]
            for k in range(self.replan_steps):
                step = chunk[min(k, len(chunk) - 1), slot:slot + ARM_DIM]
                p = T_world_bev[:3, :3] @ step[:3] + T_world_bev[:3, 3]
                R = T_world_bev[:3, :3] @ rot6d_to_matrix(step[3:9])
                rotvec = Rotation.from_matrix(R @ T_prev[:3, :3].T).as_rotvec()
                a = actions[k, 7 * i:7 * i + 7]
                a[:3] = np.clip(POSITION_GAIN * (p - T_prev[:3, 3]), -ACTION_LIMIT, ACTION_LIMIT)
                a[3:6] = np.clip(ROTATION_GAIN * rotvec, -ACTION_LIMIT, ACTION_LIMIT)
                a[6] = 1.0 if step[9] > 0.5 else -1.0
                T_prev = np.eye(4)
                T_prev[:3, :3], T_prev[:3, 3] = R, p
        return actions


def evaluate(exp: DictConfig, checkpoint: str, condition: str, progress: bool = True, dataset_config=None,
             bev_for=None) -> list[dict]:
    """Run ``exp.eval.episodes`` seeded episodes per robot under ``condition``; one result row each.

    ``dataset_config(name)`` composes a dataset's config (default: ``load_dataset_config`` on ``conf/``);
    ``bev_for(name)`` gives its BEV settings (default: the config's ``bev``; the asset passes the aligned
    store's record, which holds a suggested RoI).
    """
    from tqdm import tqdm

    from dexbev.config import load_dataset_config
    from dexbev.train import load_policy

    dataset_config = dataset_config or load_dataset_config
    model, state = load_policy(checkpoint)
    torch.set_num_threads(1)
    rows = []
    for robot_name, dataset in exp.eval.robots.items():
        ds_cfg = dataset_config(dataset)
        bev = bev_for(dataset) if bev_for else OmegaConf.to_container(ds_cfg.bev, resolve=True)
        size = tuple(ds_cfg.source.image_size) if ds_cfg.source.get("image_size") else None
        with BenchmarkEnv(exp.eval.task, robot_name, image_size=size) as env:
            controller = BevPolicyController(model, state["tasks"], bev, env.robot, env.arm_order, exp.eval.replan_steps)
            seeds = range(int(exp.eval.seed), int(exp.eval.seed) + int(exp.eval.episodes))
            for seed in tqdm(seeds, desc=f"eval {exp.name} {robot_name} {condition}", disable=not progress):
                start = time.perf_counter()
                result = rollout(controller, exp.eval.task, robot_name, condition, seed, env=env)
                rows.append({"experiment": str(exp.name), "robot": robot_name, "dataset": dataset, "task": str(exp.eval.task),
                             "condition": condition, "seed": seed, "success": bool(result.success), "steps": int(result.steps),
                             "seconds": time.perf_counter() - start, "checkpoint": str(checkpoint),
                             "checkpoint_steps": int(state["steps"])})
    return rows
