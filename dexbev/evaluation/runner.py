"""Closed-loop evaluation of a trained policy in the simulated benchmark: the library behind ``sim_evaluation``.

Each checkpoint is driven by its policy family's controller (``dexbev.policies``). The flow policy's, on each
replanning step, builds the BEV image from the simulator's RGB-D cameras in the BEV frame of the robot's dataset
(``eval.robots`` maps robot -> dataset; a multi-task checkpoint's ``eval.tasks`` maps task -> robot -> dataset),
samples an action chunk (absolute 20-D TCP poses in that frame) and hands it to the ``ChunkTracker``
(``dexbev.policies.control``), which follows it at a pace the arm can keep for the next ``eval.replan_steps``
control steps. Images are rendered only on replanning steps; an episode ends at success (robosuite's check, held
for ``success_hold_steps``) or at the horizon. Episodes run in
``eval.workers`` processes, one per core, each on one ``EvalJob``.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from dexbev.align.stage import configured_bev_frame
from dexbev.config import EvalConfig
from dexbev.data.checks import load_dataset_config
from dexbev.data.store import EpisodeStore, StoreError
from dexbev.io import KeptResults, file_sha256
from dexbev.policies import ControlSettings, family_of
from dexbev.policies.checkpoint import read_checkpoint
from dexbev.policies.frames import trained_bev
from dexbev.progress import progress_bar
from dexbev.sim.benchmark import BenchmarkEnv, rollout
from dexbev.sim.render_mesh import RENDER_MESHES, render_identity


@dataclass(frozen=True)
class EvalJob:
    """One worker's share of an evaluation: ``seeds`` episodes of one robot under one condition (picklable)."""

    checkpoint: str
    task: str
    robot: str
    condition: str
    seeds: tuple[int, ...]
    bev: dict = field(hash=False)  # the dataset's BEV frame settings (``frame``, ``roi``, and the raster's keys)
    image_size: tuple[int, int] | None = None  # the dataset's camera size (default: the benchmark's)
    replan_steps: int = EvalConfig.replan_steps
    control: dict | None = field(default=None, hash=False)  # ``ChunkTracker`` overrides (``eval.control``)
    noise_scale: float = EvalConfig.noise_scale  # the flow's starting-noise scale (sampling temperature)
    dataset: str = ""  # the dataset whose frame and cameras the job uses, recorded in each row


def run_episodes(job: EvalJob, on_episode=None, kept: KeptResults | None = None) -> list[dict]:
    """Run ``job``'s episodes; one result row each. ``on_episode()``, in-process only, is called after each
    episode, for a progress bar. With ``kept``, each finished episode's row is kept there, and the episodes it
    already holds are read, not run again."""
    rows = {}
    for seed in job.seeds:
        row = kept.get(episode_key(job, seed)) if kept is not None else None
        if row is not None:
            rows[int(seed)] = row
            if on_episode is not None:
                on_episode()
    todo = [int(s) for s in job.seeds if int(s) not in rows]
    if not todo:
        return [rows[int(s)] for s in job.seeds]
    torch.set_num_threads(1)
    state = read_checkpoint(job.checkpoint)
    with BenchmarkEnv(job.task, job.robot, image_size=job.image_size) as env:
        controller = job_controller(job, state, env)
        for seed in todo:
            start = time.perf_counter()
            result = rollout(controller, job.task, job.robot, job.condition, seed, env=env)
            rows[seed] = {
                "robot": job.robot,
                "task": job.task,
                "condition": job.condition,
                "seed": int(seed),
                "success": bool(result.success),
                "steps": int(result.steps),
                "seconds": time.perf_counter() - start,
                "checkpoint": str(job.checkpoint),
                "checkpoint_steps": int(state["steps"]),
                "min_tcp_object_m": result.min_tcp_object_m,
                "max_object_lift_m": result.max_object_lift_m,
                "final_target_m": result.final_target_m,
                "min_tcp_target_m": result.min_tcp_target_m,
            }
            if kept is not None:
                kept.put(episode_key(job, seed), rows[seed])
            if on_episode is not None:
                on_episode()
    return [rows[int(s)] for s in job.seeds]


def job_controller(job: EvalJob, state: dict, env: BenchmarkEnv):
    """The controller that evaluates checkpoint ``state`` (``read_checkpoint``) in ``env`` with ``job``'s settings."""
    settings = ControlSettings(trained_bev(state, job.bev), job.replan_steps, job.control, job.noise_scale)
    return family_of(state).controller(state, env, settings)


def episode_key(job: EvalJob, seed: int) -> str:
    return f"{job.task}-{job.robot}-{int(seed):07d}"


def bev_frame_for(cfg: DictConfig, aligned_root) -> dict:
    """The BEV frame an evaluation in dataset ``cfg``'s frame uses: its aligned store's record, or, with no aligned
    store, the same record from a config whose RoI is configured (so a committed checkpoint is evaluated on a fresh
    machine without regenerating its demos)."""
    try:
        return dict(EpisodeStore(aligned_root).info.bev)
    except StoreError:
        frame = configured_bev_frame(cfg)
        if frame is None:
            raise FileNotFoundError(
                f"dataset '{cfg.name}': no aligned store at {aligned_root}, and its BEV RoI is suggested from the "
                "demos (bev.roi: suggest or unset): build the dataset's aligned stage first"
            ) from None
        return frame


def eval_jobs(exp: DictConfig, checkpoint: str, condition: str, dataset_config=None, bev_for=None) -> list[EvalJob]:
    """The experiment's episodes under ``condition`` as jobs: per task and robot, its seeds split over
    ``eval.workers``."""
    dataset_config = dataset_config or load_dataset_config
    ev = EvalConfig.of(exp)
    workers = max(1, ev.workers)
    seeds = list(range(ev.seed, ev.seed + ev.episodes))
    jobs = []
    for task, robot, dataset in ev.cells():
        cfg = dataset_config(dataset)
        bev = dict(bev_for(dataset)) if bev_for else OmegaConf.to_container(cfg.bev, resolve=True)
        size = tuple(cfg.source.image_size) if cfg.source.get("image_size") else None
        job = EvalJob(
            str(checkpoint), task, robot, condition, (), bev, size, ev.replan_steps, ev.control, ev.noise_scale, dataset
        )
        for part in np.array_split(np.array(seeds), min(workers, len(seeds))) if seeds else []:
            jobs.append(replace(job, seeds=tuple(int(s) for s in part)))
    return jobs


def evaluate(
    exp: DictConfig,
    checkpoint: str,
    condition: str,
    progress: bool = True,
    dataset_config=None,
    bev_for=None,
    keep: str | Path | None = None,
) -> list[dict]:
    """Run ``exp.eval.episodes`` seeded episodes per task and robot under ``condition``; one result row each.

    ``dataset_config(name)`` composes a dataset's config (default: ``load_dataset_config`` on ``conf/``);
    ``bev_for(name)`` gives its BEV settings (default: the config's ``bev``; the asset passes the aligned
    store's record, which holds a suggested RoI). ``keep``: a folder that keeps each finished episode's row
    (``kept_episodes``), so a rerun after a crash runs only the episodes not yet done; the caller removes it once
    the rows are written.
    """
    jobs = eval_jobs(exp, checkpoint, condition, dataset_config, bev_for)
    kept = kept_episodes(keep, jobs) if keep is not None else None
    workers = max(1, EvalConfig.of(exp).workers)
    rows = []
    bar = progress_bar(
        total=sum(len(j.seeds) for j in jobs), desc=f"eval {exp.name} {condition}", unit="episode", disable=not progress
    )
    if kept is not None and len(kept):
        bar.write(f"eval {exp.name} {condition}: reading {len(kept)} episodes an interrupted run finished ({keep})")
    if workers == 1:
        for job in jobs:
            for row in run_episodes(job, on_episode=lambda: bar.update(1), kept=kept):
                rows.append({"experiment": str(exp.name), "dataset": job.dataset, **row})
    else:
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(run_episodes, job, kept=kept): job for job in jobs}
            pending = set(futures)
            while pending:
                # The workers' episodes reach the bar through the kept folder as each one finishes; without one,
                # a job's episodes when the job does.
                finished, pending = wait(pending, timeout=5.0, return_when=FIRST_COMPLETED)
                for fut in finished:
                    for row in fut.result():
                        rows.append({"experiment": str(exp.name), "dataset": futures[fut].dataset, **row})
                done = len(kept) if kept is not None else len(rows)
                bar.update(max(done, len(rows)) - bar.n)
    bar.close()
    return sorted(rows, key=lambda r: (r["task"], r["robot"], r["seed"]))


def kept_episodes(folder: str | Path, jobs: list[EvalJob]) -> KeptResults:
    """The folder keeping an evaluation's finished episodes, stamped with what its rows depend on: the
    checkpoint's bytes, the renderer's meshes and each job's settings (its cell, frame, control and noise), not
    how the seeds are split over workers. Another checkpoint, condition or setting clears it."""
    cells = {json.dumps({**asdict(j), "seeds": None, "checkpoint": None}, sort_keys=True, default=str) for j in jobs}
    identity = {
        "checkpoint_sha256": file_sha256(jobs[0].checkpoint) if jobs else None,
        "render_meshes": render_identity(RENDER_MESHES),  # what the benchmark's cameras draw
        "cells": sorted(cells),
        "seeds": sorted({int(s) for j in jobs for s in j.seeds}),
    }
    return KeptResults(folder, identity, what="evaluation episode")
