"""Closed-loop evaluation of a trained policy in the simulated benchmark: the library behind ``sim_evaluation``.

On each replanning step the controller builds the BEV image from the simulator's RGB-D cameras in
the BEV frame of the robot's dataset (``eval.robots`` maps robot -> dataset), samples an action chunk
(absolute 20-D TCP poses in that frame) and hands it to the ``ChunkTracker`` (``dexbev.control``),
which follows it at a pace the arm can keep for the next ``eval.replan_steps`` control steps. Images
are rendered only on replanning steps; an episode ends at success (robosuite's check, held for
``success_hold_steps``) or at the horizon. Episodes run in ``eval.workers`` processes, one per core.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from dexbev.align.frames import heading_frame, roi_frame
from dexbev.control import ChunkController, ChunkTracker
from dexbev.data.cache import bev_vertex_map, object_state, view_sample
from dexbev.geometry import BevGrid, CameraView, bev_from_views, invert_transform, matrix_to_quat, transforms_to_poses
from dexbev.layout import pack_state

def bev_frame(bev: dict):
    """``obs -> T_world_bev`` for a dataset's BEV settings (``frame``, ``roi``)."""
    if bev["frame"] == "robot_base":
        return lambda obs: heading_frame(obs["T_world_base"])
    if not isinstance(bev.get("roi"), dict):
        raise ValueError(f"BEV frame roi_bottom_center needs an RoI {{center, size}}, got {bev.get('roi')!r}")
    T = roi_frame(bev["roi"])
    return lambda obs: T


def observation_bev(obs: dict, T_world_bev: np.ndarray, grid: BevGrid):
    """The BEV image of a benchmark observation: all its RGB-D cameras, in the BEV frame ``T_world_bev``."""
    T_bev_world = invert_transform(T_world_bev)
    views = [CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
             for c in obs["images"]]
    return bev_from_views(views, grid)


class PolicyChunks:
    """Chunks sampled from a ``FlowPolicy`` on what it reads: the BEV image built from the observation's
    cameras, or (the privileged-state baseline) the simulator's object poses; always the proprioception."""

    def __init__(self, model, tasks: list[str], grid: dict | None, robot, objects: list[str] = (), seed: int = 0,
                 noise_scale: float = 1.0):
        self.model, self.tasks, self.robot, self.objects = model, tasks, robot, list(objects)
        self.noise_scale = float(noise_scale)
        # The grid the policy was trained on (its checkpoint's); a policy that reads no BEV needs none.
        self.grid = BevGrid.from_config(grid) if grid else None
        if self.grid is None and set(model.inputs) & {"bev_rgb", "bev_height", "bev_vertex"}:
            raise ValueError("PolicyChunks: this policy reads the BEV image, so it needs the BEV grid it was trained on")
        self.cell_centers = self.grid.cell_centers() if self.grid else None
        self.generator = torch.Generator().manual_seed(int(seed))

    @property
    def needs_images(self) -> bool:
        return any(k.startswith("bev_") or k.endswith(".rgb") for k in self.model.inputs)

    def reset(self, seed: int):
        """Each episode samples its chunks from its own seed, so runs are reproducible."""
        self.generator.manual_seed(int(seed))

    def observation(self, obs: dict, T_world_bev: np.ndarray) -> dict:
        """The policy's input tensors (batch of one) from a benchmark observation."""
        T_bev_world = invert_transform(T_world_bev)
        T_bev_tcp = np.stack([T_bev_world @ obs["T_world_base"] @ obs["T_base_tcp"][a] for a in self.robot.arm_names])
        g = np.array([obs["gripper"][a] for a in self.robot.arm_names])
        proprio, _ = pack_state(T_bev_tcp[:, :3, 3], matrix_to_quat(T_bev_tcp[:, :3, :3]), g)
        task = self.tasks.index(obs["instruction"]) if obs["instruction"] in self.tasks else 0
        out = {"proprio": torch.from_numpy(proprio[None]).float(), "task_id": torch.tensor([task]),
               "T_bev_base": torch.from_numpy(T_bev_world @ obs["T_world_base"])[None].float()}
        inputs = set(self.model.inputs)
        if "embodiment_id" in inputs:
            out["embodiment_id"] = torch.tensor([self.model.cfg.embodiments.index(self.robot.name)])
        if inputs & {"bev_rgb", "bev_height", "bev_vertex"}:
            bev = observation_bev(obs, T_world_bev, self.grid)
            out["bev_rgb"], out["bev_height"] = torch.from_numpy(bev.rgb[None]), torch.from_numpy(bev.height[None])
            out["bev_vertex"] = torch.from_numpy(bev_vertex_map(bev.height, self.cell_centers)[None])
        cfg = self.model.cfg
        for cam in cfg.cameras:
            if f"{cam}.rgb" not in inputs:
                continue
            depth = obs["depth"][cam] if cam in cfg.depth_cameras else None
            view = view_sample(obs["images"][cam], depth, obs["K"][cam], T_bev_world @ obs["T_world_cam"][cam], cfg.view_size)
            for key, value in view.items():
                out[f"{cam}.{key}"] = torch.from_numpy(np.asarray(value)[None])
        if "object_state" in self.model.inputs:
            poses = np.stack([transforms_to_poses(T_bev_world @ obs["object_poses"][o]) for o in self.objects])
            out["object_state"] = torch.from_numpy(object_state(poses)[None]).float()
        return out

    def __call__(self, obs: dict, T_world_bev: np.ndarray) -> np.ndarray:
        chunk = self.model.sample(self.observation(obs, T_world_bev), generator=self.generator, noise_scale=self.noise_scale)
        return chunk[0].numpy().astype(np.float64)


def policy_controller(model, tasks, bev: dict, env, spacing: float, replan_steps: int, control: dict | None = None,
                      objects: list[str] = (), grid: dict | None = None, noise_scale: float = 1.0):
    """The evaluation controller: policy chunks through a ``ChunkTracker`` (``control`` overrides its defaults).
    ``bev`` gives the BEV frame (``frame``, ``roi``); ``grid`` the raster (default: ``bev``'s own keys);
    ``noise_scale`` the flow's starting noise (``FlowExpert.sample``)."""
    tracker = ChunkTracker(chunk_spacing=spacing, **(control or {}))
    chunks = PolicyChunks(model, tasks, grid or (bev if "extent" in bev else None), env.robot, objects, noise_scale=noise_scale)
    return ChunkController(env.robot, env.arm_order, bev_frame(bev), tracker, replan_steps, plan=chunks)


def run_episodes(checkpoint: str, task: str, robot: str, condition: str, seeds: list[int], bev: dict,
                 image_size: tuple[int, int] | None, replan_steps: int, control: dict | None = None,
                 noise_scale: float = 1.0, on_episode=None) -> list[dict]:
    """One worker's share: ``seeds`` episodes of one robot under one condition (picklable arguments only;
    ``on_episode()``, in-process only, is called after each episode, for a progress bar)."""
    from dexbev.sim.benchmark import BenchmarkEnv, rollout
    from dexbev.train import load_policy

    torch.set_num_threads(1)
    model, state = load_policy(checkpoint)
    rows = []
    with BenchmarkEnv(task, robot, image_size=image_size) as env:
        controller = policy_controller(model, state["tasks"], bev, env, float(state["chunk_spacing"]), replan_steps, control,
                                       state.get("objects", []), state.get("grid"), noise_scale)
        for seed in seeds:
            start = time.perf_counter()
            result = rollout(controller, task, robot, condition, int(seed), env=env)
            rows.append({"robot": robot, "task": task, "condition": condition, "seed": int(seed), "success": bool(result.success),
                         "steps": int(result.steps), "seconds": time.perf_counter() - start, "checkpoint": str(checkpoint),
                         "checkpoint_steps": int(state["steps"]), "min_tcp_object_m": result.min_tcp_object_m,
                         "max_object_lift_m": result.max_object_lift_m})
            if on_episode is not None:
                on_episode()
    return rows


def evaluate(exp: DictConfig, checkpoint: str, condition: str, progress: bool = True, dataset_config=None,
             bev_for=None) -> list[dict]:
    """Run ``exp.eval.episodes`` seeded episodes per robot under ``condition``; one result row each.

    ``dataset_config(name)`` composes a dataset's config (default: ``load_dataset_config`` on ``conf/``);
    ``bev_for(name)`` gives its BEV settings (default: the config's ``bev``; the asset passes the aligned
    store's record, which holds a suggested RoI).
    """
    import multiprocessing as mp

    from tqdm import tqdm

    from dexbev.config import load_dataset_config

    dataset_config = dataset_config or load_dataset_config
    ev = exp.eval
    control = OmegaConf.to_container(ev.control, resolve=True) if ev.get("control") else None
    workers = max(1, int(ev.get("workers", 1)))
    noise_scale = float(ev.get("noise_scale", 1.0))
    jobs = []
    for robot, dataset in ev.robots.items():
        cfg = dataset_config(dataset)
        bev = dict(bev_for(dataset)) if bev_for else OmegaConf.to_container(cfg.bev, resolve=True)
        size = tuple(cfg.source.image_size) if cfg.source.get("image_size") else None
        seeds = list(range(int(ev.seed), int(ev.seed) + int(ev.episodes)))
        if not seeds:
            continue
        for part in np.array_split(np.array(seeds), min(workers, len(seeds))):
            jobs.append(((str(checkpoint), str(ev.task), robot, condition, part.tolist(), bev, size, int(ev.replan_steps), control,
                          noise_scale),
                         dataset))
    rows = []
    bar = tqdm(total=sum(len(j[0][4]) for j in jobs), desc=f"eval {exp.name} {condition}", unit="episode", disable=not progress)
    if workers == 1:
        for args, dataset in jobs:
            for row in run_episodes(*args, on_episode=lambda: bar.update(1)):
                rows.append({"experiment": str(exp.name), "dataset": dataset, **row})
    else:
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(run_episodes, *args): dataset for args, dataset in jobs}
            for fut in as_completed(futures):
                for row in fut.result():
                    rows.append({"experiment": str(exp.name), "dataset": futures[fut], **row})
                bar.update(len(fut.result()))
    bar.close()
    return sorted(rows, key=lambda r: (r["robot"], r["seed"]))
