"""The benchmark's controller: a ``FlowPolicy``'s chunks, sampled from the observation
(``dexbev.policies.flow.observation``), handed to the ``ChunkTracker`` (``dexbev.policies.control``)."""

from __future__ import annotations

from dexbev.config import NOISE_SCALE
from dexbev.policies.control import ChunkController, ChunkTracker
from dexbev.policies.flow.observation import PolicyChunks
from dexbev.policies.frames import bev_frame


def policy_controller(
    model,
    tasks,
    bev: dict,
    env,
    spacing: float,
    replan_steps: int,
    control: dict | None = None,
    objects: list[str] = (),
    grid: dict | None = None,
    noise_scale: float = NOISE_SCALE,
):
    """The evaluation controller: policy chunks through a ``ChunkTracker`` (``control`` overrides its defaults).
    ``bev`` gives the BEV frame (``frame``, ``roi``); ``grid`` the raster (default: ``bev``'s own keys);
    ``noise_scale`` the flow's starting noise (``FlowExpert.sample``)."""
    tracker = ChunkTracker(chunk_spacing=spacing, **(control or {}))
    chunks = PolicyChunks(
        model, tasks, grid or (bev if "extent" in bev else None), env.robot, objects, noise_scale=noise_scale
    )
    return ChunkController(env.robot, env.arm_order, bev_frame(bev), tracker, replan_steps, plan=chunks)
