"""A raw observation turned into the tensors a ``FlowPolicy`` reads (openpi's ``policies/`` role), in the BEV frame
of the robot's dataset: what the benchmark's controller (``dexbev.policies.flow.controller``) and a deployed policy
(``dexbev.policies.flow.deployed``) both sample chunks from.

The adapter builds the BEV image from the observation's RGB-D cameras, the per-camera view samples
(image, vertex map or spectrum) and the proprioception exactly as the BEV cache built them for training
(``dexbev.data.cache``), so a policy sees the same inputs in training and in closed loop
(``python -m dexbev.diagnostics.input_check`` checks it).
"""

from __future__ import annotations

import numpy as np
import torch

from dexbev.config import NOISE_SCALE
from dexbev.data.cache import bev_cell_template, bev_vertex_map, object_state, view_sample
from dexbev.data.robot_layer import DEFAULT_MASKING, RobotMasking, SceneBev, scene_bev
from dexbev.geometry import BevGrid, CameraView, invert_transform, transforms_to_poses
from dexbev.policies.flow.bev_input import as_read
from dexbev.policies.frames import bev_proprio


def observation_bev(
    obs: dict,
    T_world_bev: np.ndarray,
    grid: BevGrid,
    robot=None,
    masking: RobotMasking = DEFAULT_MASKING,
    cameras: list[str] | None = None,
) -> SceneBev:
    """The BEV of a benchmark observation: its RGB-D ``cameras`` (default: all), in the BEV frame ``T_world_bev``;
    with the ``robot`` (``dexbev.robots.Robot``), its pixels left out and its model drawn as the robot layer."""
    T_bev_world = invert_transform(T_world_bev)
    views = [
        CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
        for c in obs["images"]
        if cameras is None or c in cameras
    ]
    if robot is None:
        return scene_bev(views, grid)
    surface = robot.surface(obs["joint_positions"], obs["gripper"])
    return scene_bev(views, grid, surface, T_bev_world @ obs["T_world_base"], masking)


class PolicyChunks:
    """Chunks sampled from a ``FlowPolicy`` on what it reads: the BEV image built from the observation's
    cameras, or (the privileged-state baseline) the simulator's object poses; always the proprioception."""

    def __init__(
        self,
        model,
        tasks: list[str],
        grid: dict | None,
        robot,
        objects: list[str] = (),
        seed: int = 0,
        noise_scale: float = NOISE_SCALE,
    ):
        self.model, self.tasks, self.robot, self.objects = model, tasks, robot, list(objects)
        self.noise_scale = float(noise_scale)
        # The grid the policy was trained on (its checkpoint's); a policy that reads no BEV needs none.
        self.grid = BevGrid.from_config(grid) if grid else None
        if self.grid is None and set(model.inputs) & {"bev_rgb", "bev_height", "bev_vertex"}:
            raise ValueError(
                "PolicyChunks: this policy reads the BEV image, so it needs the BEV grid it was trained on"
            )
        self.cell_template = bev_cell_template(self.grid.cell_centers()) if self.grid else None
        # The robot layer, as the policy's training cache drew it (its grid records it).
        self.robot_layer = bool(grid and grid.get("robot_layer", False))
        self.masking = RobotMasking(margin_px=int((grid or {}).get("robot_mask_margin_px", 1)))
        self.bev_cameras = (grid or {}).get("cameras")  # the cameras the training cache built its BEV from
        self.generator = torch.Generator().manual_seed(int(seed))
        self.last_input: dict | None = None

    @property
    def needs_images(self) -> bool:
        return any(k.startswith("bev_") or k.endswith(".rgb") for k in self.model.inputs)

    def reset(self, seed: int):
        """Each episode samples its chunks from its own seed, so runs are reproducible."""
        self.generator.manual_seed(int(seed))

    def observation(self, obs: dict, T_world_bev: np.ndarray) -> dict:
        """The policy's input tensors (batch of one) from a benchmark observation."""
        T_bev_world = invert_transform(T_world_bev)
        proprio = bev_proprio(obs, self.robot, T_bev_world)
        task = self.tasks.index(obs["instruction"]) if obs["instruction"] in self.tasks else 0
        out = {
            "proprio": torch.from_numpy(proprio[None]).float(),
            "task_id": torch.tensor([task]),
            "T_bev_base": torch.from_numpy(T_bev_world @ obs["T_world_base"])[None].float(),
        }
        inputs = set(self.model.inputs)
        if "embodiment_id" in inputs:
            out["embodiment_id"] = torch.tensor([self.model.cfg.embodiments.index(self.robot.name)])
        if inputs & {"bev_rgb", "bev_height", "bev_vertex", "bev_robot"}:
            robot = self.robot if self.robot_layer else None
            scene = observation_bev(obs, T_world_bev, self.grid, robot, self.masking, self.bev_cameras)
            bev = scene.image
            out["bev_rgb"], out["bev_height"] = torch.from_numpy(bev.rgb[None]), torch.from_numpy(bev.height[None])
            out["bev_vertex"] = torch.from_numpy(bev_vertex_map(bev.height, self.cell_template)[None])
            if self.robot_layer:
                out["bev_robot"] = torch.from_numpy(scene.robot_slab()[None])
        cfg = self.model.cfg
        for cam in cfg.cameras:
            if f"{cam}.rgb" not in inputs:
                continue
            depth = obs["depth"][cam] if cam in cfg.depth_cameras else None
            view = view_sample(
                obs["images"][cam], depth, obs["K"][cam], T_bev_world @ obs["T_world_cam"][cam], cfg.view_size
            )
            for key, value in view.items():
                out[f"{cam}.{key}"] = torch.from_numpy(np.asarray(value)[None])
        if "object_state" in self.model.inputs:
            # One slot per object the policy trained on, zeros for those this task has not (BevCacheDataset).
            state = np.zeros((len(self.objects), 9), np.float32)
            for i, name in enumerate(self.objects):
                if name in obs["object_poses"]:
                    state[i] = object_state(transforms_to_poses(T_bev_world @ obs["object_poses"][name])[None])
            out["object_state"] = torch.from_numpy(state.reshape(1, -1))
        return out

    def bev_as_read(self, inputs: dict) -> np.ndarray:
        """(R, R, 3) uint8: the BEV colour of ``observation``'s ``inputs`` as the policy reads it (filled and the
        robot drawn as its config says: ``bev_input.as_read``)."""
        read, _ = as_read(inputs, self.model.cfg, self.model.encoder.bounds)
        return read["bev_rgb"][0].numpy()

    def __call__(self, obs: dict, T_world_bev: np.ndarray) -> np.ndarray:
        self.last_input = self.observation(obs, T_world_bev)  # what the policy read last (a filmstrip shows it)
        chunk = self.model.sample(self.last_input, generator=self.generator, noise_scale=self.noise_scale)
        return chunk[0].numpy().astype(np.float64)
