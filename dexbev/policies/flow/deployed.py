"""A checkpoint on a robot: ``dexbev.policies.load(path, robot=..., T_world_bev=...)`` returns this policy, whose
``act(observation)`` takes a raw observation and returns the next action chunk as TCP poses in the robot's base
frame with gripper targets, ready for a controller (docs/deploy.md; ``python -m dexbev.serve`` puts it behind
openpi's WebSocket protocol).

The observation (numpy arrays; keys as in docs/deploy.md):

    images        {camera: (H, W, 3) uint8}           every camera the checkpoint reads
    depth         {camera: (H, W) float metres}       optional; required for the cameras the BEV is built from
    K             {camera: (3, 3)}                     OpenCV intrinsics
    T_world_cam   {camera: (4, 4)}                     OpenCV camera -> world
    T_world_base  (4, 4)                               optional (default: the base is the world origin)
    joint_positions (J,)                               the model's joints in order; and/or
    T_base_tcp    (A, 4, 4)                            the TCP poses (from FK when only joints are given)
    gripper       (A,)                                 0 open .. 1 closed
    instruction   str                                  one of the checkpoint's tasks
    T_world_bev   (4, 4)                               optional: overrides the deployment's BEV frame

With no ``T_world_bev`` from ``load()`` or the observation, a checkpoint trained in a frame that follows the table
(``bev.frame: table``) places it on the table its ``table_camera`` sees in each observation, as its training data
were placed (``dexbev.policies.frames.ObservedTableFrame``): that camera's depth, ``K`` and ``T_world_cam`` are then
required.

The policy builds its BEV image, vertex maps and spectra itself (``dexbev.policies.flow.observation``), exactly as the
benchmark does, and samples the chunk from its own seeded generator: the same seed and observations give the same
chunks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dexbev.config import NOISE_SCALE
from dexbev.geometry import check_transform, invert_transform
from dexbev.io import file_sha256
from dexbev.layout import unpack_state
from dexbev.policies.checkpoint import read_checkpoint
from dexbev.policies.flow.checkpoint import flow_policy
from dexbev.policies.flow.observation import PolicyChunks
from dexbev.policies.frames import LEGACY_FRAME, ObservedTableFrame
from dexbev.robots import load_robot


class BadObservation(ValueError):
    """An observation the checkpoint cannot act on; the message names the key and what was expected."""


class DeployedPolicy:
    """A flow-policy checkpoint with its robot and BEV frame: ``act(observation) -> chunk``."""

    def __init__(
        self, checkpoint: str | Path, robot: str, T_world_bev=None, seed: int = 0, noise_scale: float = NOISE_SCALE
    ):
        state = read_checkpoint(checkpoint)
        self.model = flow_policy(state)
        self.robot = load_robot(robot)
        embodiments = list(self.model.cfg.embodiments or [])
        if embodiments and self.robot.name not in embodiments:
            raise ValueError(f"{checkpoint} was trained on the robots {embodiments}, not {self.robot.name!r}")
        self.checkpoint, self.sha256, self.state = str(checkpoint), file_sha256(checkpoint), state
        self.tasks = list(state["tasks"])
        self.T_world_bev = None if T_world_bev is None else _transform(T_world_bev, "T_world_bev")
        trained = state.get("bev_frame") or LEGACY_FRAME
        self.follow_table = None
        if self.T_world_bev is None and trained["frame"] == "table":
            self.follow_table = ObservedTableFrame(trained["roi"], trained["table_camera"])
        self.seed, self.noise_scale = int(seed), float(noise_scale)
        self.chunks = PolicyChunks(
            self.model, self.tasks, state.get("grid"), self.robot, state.get("objects", ()), seed, noise_scale
        )
        if "object_state" in self.model.inputs:
            raise ValueError(f"{checkpoint} reads the simulator's object poses (a privileged-state policy)")
        self.view_cameras = [c for c in self.model.cfg.cameras if f"{c}.rgb" in self.model.inputs]
        self.reads_bev = bool(set(self.model.inputs) & {"bev_rgb", "bev_height", "bev_vertex"})

    def fork(self, seed: int | None = None) -> DeployedPolicy:
        """The same weights with a generator of their own from ``seed``: one per client of a server, so each
        client's chunks depend on its own observations alone."""
        import copy

        import torch

        twin = copy.copy(self)
        twin.chunks = copy.copy(self.chunks)
        twin.chunks.generator = torch.Generator().manual_seed(self.seed if seed is None else int(seed))
        if self.follow_table is not None:  # each client's table is its own
            twin.follow_table = ObservedTableFrame(self.follow_table.roi, self.follow_table.camera)
        return twin

    def reset(self, seed: int | None = None) -> None:
        """Start the chunks' noise again from ``seed`` (default: the policy's own)."""
        self.chunks.reset(self.seed if seed is None else seed)
        if self.follow_table is not None:
            self.follow_table.reset()

    @property
    def metadata(self) -> dict:
        """What a client needs to know: the cameras, tasks, robot, chunk layout and the checkpoint's identity."""
        return {
            "policy": "dexbev",
            "checkpoint": Path(self.checkpoint).name,
            "sha256": self.sha256,
            "experiment": str(self.state.get("experiment", "")),
            "robot": self.robot.name,
            "arms": self.robot.arm_names,
            "joint_names": self.robot.joint_names,
            "cameras": self.view_cameras,
            "depth_cameras": [c for c in self.model.cfg.depth_cameras if c in self.view_cameras],
            "bev": self.reads_bev,
            "tasks": self.tasks,
            "chunk_steps": int(self.model.cfg.chunk_steps),
            "chunk_spacing": float(self.state.get("chunk_spacing", 0.0)),
            "action": "tcp_poses (C, A, 4, 4) T_base_tcp, gripper (C, A) 0 open .. 1 closed",
        }

    def act(self, observation: dict) -> dict:
        """The next chunk: ``tcp_poses`` (C, A, 4, 4) in the base frame, ``gripper`` (C, A) targets, and
        ``actions`` (C, 20) as the policy wrote them in the BEV frame (``dexbev.layout``)."""
        obs, T_world_bev = self._observation(observation)
        actions = self.chunks(obs, T_world_bev)
        positions, rotations, gripper = unpack_state(actions, np.arange(2) < len(self.robot.arms))
        T_bev_tcp = np.tile(np.eye(4), positions.shape[:2] + (1, 1))
        T_bev_tcp[..., :3, :3], T_bev_tcp[..., :3, 3] = rotations, positions
        T_base_bev = invert_transform(obs["T_world_base"]) @ T_world_bev
        return {
            "tcp_poses": (T_base_bev @ T_bev_tcp).astype(np.float64),
            "gripper": np.clip(gripper, 0.0, 1.0),
            "actions": actions,
            "T_world_bev": T_world_bev,
        }

    def _observation(self, raw: dict) -> tuple[dict, np.ndarray]:
        if not isinstance(raw, dict):
            raise BadObservation(f"an observation is a dict of arrays, got {type(raw).__name__}")
        for key in ("images", "depth", "K", "T_world_cam"):
            if raw.get(key) is not None and not isinstance(raw[key], dict):
                raise BadObservation(f"{key} must be a dict camera -> array, got {type(raw[key]).__name__}")
        T_world_bev = _transform(raw["T_world_bev"], "T_world_bev") if "T_world_bev" in raw else self.T_world_bev
        if T_world_bev is None and self.follow_table is None:
            raise BadObservation("no BEV frame: give T_world_bev to load() or in the observation")
        n_arms = len(self.robot.arms)
        obs = {"T_world_base": _transform(raw.get("T_world_base", np.eye(4)), "T_world_base")}
        instruction = raw.get("instruction")
        if not isinstance(instruction, str) or instruction not in self.tasks:
            raise BadObservation(f"instruction {instruction!r} is not one of the checkpoint's tasks {self.tasks}")
        obs["instruction"] = instruction
        obs["gripper"] = dict(zip(self.robot.arm_names, _array(raw, "gripper", (n_arms,))))
        if raw.get("joint_positions") is not None:
            q = _array(raw, "joint_positions", (len(self.robot.joint_names),))
            obs["joint_positions"] = q
            fk = self.robot.fk(q)
            obs["T_base_tcp"] = {a: fk[a] for a in self.robot.arm_names}
        elif raw.get("T_base_tcp") is not None:
            T = _array(raw, "T_base_tcp", (n_arms, 4, 4))
            obs["T_base_tcp"] = {a: _transform(T[i], f"T_base_tcp[{i}]") for i, a in enumerate(self.robot.arm_names)}
            if self.chunks.robot_layer and self.reads_bev:
                raise BadObservation("this checkpoint draws the robot into its BEV: it needs joint_positions")
        else:
            raise BadObservation("the observation needs joint_positions (the model's joints) or T_base_tcp")
        cameras = list(self.view_cameras)
        if self.reads_bev:
            cameras += [c for c in (self.chunks.bev_cameras or raw.get("images", {}) or []) if c not in cameras]
        if T_world_bev is None and self.follow_table.camera not in cameras:
            cameras.append(self.follow_table.camera)
        obs.update(images={}, depth={}, K={}, T_world_cam={})
        for cam in cameras:
            for key in ("images", "K", "T_world_cam"):
                if cam not in (raw.get(key) or {}):
                    raise BadObservation(f"camera {cam!r}: missing {key}[{cam!r}] (the checkpoint reads {cameras})")
            image = np.asarray(raw["images"][cam])
            if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
                raise BadObservation(f"images[{cam!r}] must be (H, W, 3) uint8, got {image.shape} {image.dtype}")
            obs["images"][cam] = image
            obs["K"][cam] = _array(raw["K"], cam, (3, 3), "K")
            obs["T_world_cam"][cam] = _transform(raw["T_world_cam"][cam], f"T_world_cam[{cam!r}]")
            depth = (raw.get("depth") or {}).get(cam)
            if depth is None and (cam in self.model.cfg.depth_cameras or self.reads_bev):
                raise BadObservation(f"camera {cam!r}: missing depth[{cam!r}] (the checkpoint lifts it with depth)")
            if depth is not None:
                obs["depth"][cam] = _array(raw["depth"], cam, image.shape[:2], "depth", finite=False)
        if self.reads_bev and not obs["images"]:
            raise BadObservation("this checkpoint builds a BEV image: the observation has no cameras")
        if T_world_bev is None:
            T_world_bev = self._table_frame(obs)
        return obs, T_world_bev

    def _table_frame(self, obs: dict) -> np.ndarray:
        camera = self.follow_table.camera
        if camera not in obs["depth"]:
            raise BadObservation(f"camera {camera!r}: missing depth[{camera!r}] (the BEV frame follows its table)")
        try:
            return self.follow_table(obs)
        except ValueError as err:
            raise BadObservation(f"the BEV frame follows the table camera {camera!r} sees: {err}") from None


def _array(raw: dict, key: str, shape: tuple, name: str | None = None, finite: bool = True) -> np.ndarray:
    label = f"{name}[{key!r}]" if name else key
    if key not in raw or raw[key] is None:
        raise BadObservation(f"missing {label}")
    try:
        value = np.asarray(raw[key], dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise BadObservation(f"{label} is not numeric: {err}") from None
    if value.shape != tuple(shape):
        raise BadObservation(f"{label} must have shape {tuple(shape)}, got {value.shape}")
    if finite and not np.all(np.isfinite(value)):
        raise BadObservation(f"{label} has non-finite values")
    return value


def _transform(value, label: str) -> np.ndarray:
    T = _array({label: value}, label, (4, 4))
    try:
        return check_transform(T, label)
    except ValueError as err:
        raise BadObservation(f"{label} is not a rigid transform ({err})") from None
