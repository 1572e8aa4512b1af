"""One training run: its setup (policy, normalisation, EMA, optimiser, loader, resume state), its loop
(warmup + cosine schedule, augmentation, time budget, resume states) and its save (checkpoint, losses)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig

from dexbev.config import TrainConfig
from dexbev.data.cache import load_cache_index
from dexbev.data.loader import BevCacheDataset, make_dataloader, prefetched
from dexbev.io import write_json
from dexbev.policies.flow.augment import augment_batch, augment_fields
from dexbev.policies.flow.cache_inputs import policy_config, training_fields
from dexbev.policies.flow.checkpoint import initial_checkpoint, save_checkpoint
from dexbev.policies.flow.configuration import PolicyConfig
from dexbev.policies.flow.modeling import FlowPolicy
from dexbev.policies.frames import frame_record
from dexbev.policies.report import bev_images, plot_losses
from dexbev.policies.runs import (
    TIMING_STEPS,
    finished_run,
    load_resume,
    process_group,
    resume_key,
    save_resume,
    seconds_of_every_process,
    stop_at_the_stop_time,
)
from dexbev.progress import progress_bar


def fit_statistics(ds: BevCacheDataset, model: FlowPolicy, limit: int = 4096) -> dict[str, list[float]]:
    """Normalisation fitted on (up to ``limit``) training samples: the relative, flattened action chunks, and
    the state encoder's input (proprio + object state)."""
    idx = np.linspace(0, len(ds) - 1, min(limit, len(ds))).astype(int)
    samples = [ds[int(i)] for i in idx]
    acts = torch.stack([s["actions"] for s in samples]).float()
    prop = torch.stack([s["proprio"] for s in samples]).float()
    rel = model.relative(acts, prop)  # un-normalised: ``model`` still has identity statistics
    out = {"action_mean": rel.mean(0).tolist(), "action_std": rel.std(0).clamp_min(1e-3).tolist()}
    if "object_state" in samples[0]:
        obs = torch.cat([prop, torch.stack([s["object_state"] for s in samples]).float()], dim=-1)
        out.update(obs_mean=obs.mean(0).tolist(), obs_std=obs.std(0).clamp_min(1e-3).tolist())
    return out


def learning_rate(step: int, total: int, peak: float, warmup: int) -> float:
    """Linear warmup to ``peak`` over ``warmup`` steps, then a cosine decay to 0 at ``total``."""
    if step < warmup:
        return peak * (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return peak * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


@dataclass
class TrainingRun:
    """What one training run holds between its setup, its loop and its save."""

    exp: DictConfig
    cache_roots: list
    out: Path
    rank: int
    world: int
    key: str
    policy_cfg: PolicyConfig
    init: dict | None
    ds: BevCacheDataset
    model: FlowPolicy
    ema: torch.optim.swa_utils.AveragedModel
    trained: torch.nn.Module
    optimiser: torch.optim.Optimizer
    sampler: torch.utils.data.Sampler | None
    loader: torch.utils.data.DataLoader
    aug_generator: torch.Generator
    resumed: dict | None
    losses: list[float] = field(default_factory=list)
    steps: int = 0
    warmup: int = 0
    seconds_before: float = 0.0  # CPU seconds the run used before this process resumed it

    def cpu_seconds(self, start: float) -> float:
        """CPU time the run has used in all: before its resume, and since ``start`` (every process's, as this one's:
        data-parallel processes run in step; ``count_every_process`` makes it exact)."""
        return self.seconds_before + self.world * (time.process_time() - start)

    def count_every_process(self, start: float) -> None:
        """From here on ``cpu_seconds`` counts what every data-parallel process has used since ``start``."""
        own = time.process_time() - start
        self.seconds_before += seconds_of_every_process(own, self.world) - self.world * own

    @property
    def resume_path(self) -> Path:
        return self.out / "resume.pt"


def train(
    exp: DictConfig, cache_roots: list[str | Path], out_dir: str | Path, progress: bool = True, wandb_run=None
) -> dict:
    """Train for ``exp.train.steps`` steps; returns ``{checkpoint, losses, final_loss, seconds, samples}``.

    AdamW with linear warmup and cosine decay, gradient clipping, and an exponential moving average of
    the weights (``train.ema_decay``) that is what the checkpoint holds for evaluation. A finished run in
    ``out_dir`` with the same model, training settings and caches is returned as it is (``reused``), so
    rerunning the graph after its training finished does not train again.
    """
    torch.manual_seed(TrainConfig.of(exp).seed)
    rank, world = process_group(exp)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    indexes = [load_cache_index(r) for r in cache_roots]
    done = finished_run(out, resume_key(exp, indexes))
    if done is not None:
        return done
    run = setup_run(exp, cache_roots, indexes, out, rank, world)
    start, wall_start = time.process_time(), time.perf_counter()  # the budget is CPU time, as the baselines'
    stopped_early = run_loop(run, start, progress, wandb_run)
    run.count_every_process(start)
    if world > 1:
        mean = torch.tensor(run.losses)
        torch.distributed.all_reduce(mean)
        run.losses = (mean / world).tolist()
        torch.distributed.barrier()
    if rank != 0:
        return {"checkpoint": str(out / "checkpoint.pt"), "losses": run.losses, "rank": rank}
    return save_run(run, (start, wall_start), stopped_early)


def setup_run(exp: DictConfig, cache_roots: list, indexes: list[dict], out: Path, rank: int, world: int) -> TrainingRun:
    """The policy (fitted normalisation, or a fine-tuning start), its EMA, optimiser and data loader, and
    the resume state when one of this run exists."""
    settings = TrainConfig.of(exp)
    _frame_entry(indexes, str(exp.name))  # data in two frames is refused before any step, not at the save
    policy_cfg = policy_config(exp, indexes)
    init = initial_checkpoint(exp, policy_cfg)
    if init is not None:
        policy_cfg = PolicyConfig.from_dict(init["policy"])
    fields, bev_vertex, embodiment = training_fields(FlowPolicy(policy_cfg))
    augment = settings.augment
    shared = set.intersection(*(set(idx["fields"]) for idx in indexes))
    fields = sorted(set(fields) | augment_fields(augment, fields, policy_cfg.tcp_cameras, shared))
    ds = BevCacheDataset(cache_roots, fields=fields, bev_vertex=bev_vertex, embodiment=embodiment)
    if init is None:
        for key, value in fit_statistics(ds, FlowPolicy(policy_cfg)).items():
            setattr(policy_cfg, key, value)
    model = FlowPolicy(policy_cfg)
    if init is not None:
        model.load_state_dict(init["state_dict"])
    ema = torch.optim.swa_utils.AveragedModel(
        model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(settings.ema_decay)
    )
    # find_unused_parameters: a model may build what its data leaves idle (the vertex-spectrum MLPs beside depth
    # cameras, the task embedding on one task).
    trained = torch.nn.parallel.DistributedDataParallel(model, find_unused_parameters=True) if world > 1 else model
    optimiser = torch.optim.AdamW(model.parameters(), lr=settings.flow_lr(), weight_decay=settings.weight_decay)
    seed = settings.seed
    sampler = torch.utils.data.DistributedSampler(ds, world, rank, seed=seed) if world > 1 else None
    loader = make_dataloader(
        ds, batch_size=settings.batch_per_process(world), num_workers=settings.workers, seed=seed, sampler=sampler
    )
    steps = settings.steps
    run = TrainingRun(
        exp,
        list(cache_roots),
        out,
        rank,
        world,
        resume_key(exp, ds.indexes),
        policy_cfg,
        init,
        ds,
        model,
        ema,
        trained,
        optimiser,
        sampler,
        loader,
        torch.Generator().manual_seed(seed + 1),
        None,
        [],
        steps,
        settings.warmup,
    )
    run.resumed = load_resume(run.resume_path, run.key)
    if run.resumed is not None:
        model.load_state_dict(run.resumed["model"])
        ema.load_state_dict(run.resumed["ema"])
        optimiser.load_state_dict(run.resumed["optimiser"])
        run.losses = list(run.resumed["losses"])
        torch.set_rng_state(run.resumed["rng"])
        run.aug_generator.set_state(run.resumed["aug_rng"])
        loader.generator.manual_seed(seed + len(run.losses))
        run.steps = int(run.resumed.get("total_steps", steps))
        run.seconds_before = float(run.resumed.get("seconds", 0.0))  # 0 for a state written before it was kept
    return run


def run_loop(run: TrainingRun, start: float, progress: bool, wandb_run) -> bool:
    """Optimise until ``run.steps`` steps are done or the time budget is spent (then True: stopped early)."""
    cfg = TrainConfig.of(run.exp)
    peak = cfg.flow_lr()
    augment = cfg.augment
    grid = run.ds.indexes[0]["grid"]
    cell_size = float(grid["extent"]) / int(grid["resolution"])
    every = int(cfg.checkpoint_every or 0)
    max_seconds = 60.0 * float(cfg.max_minutes) if cfg.max_minutes else math.inf
    image_every = int(cfg.log_images_every or 0)
    losses = run.losses
    bar = progress_bar(
        total=run.steps,
        initial=len(losses),
        desc=f"train {run.exp.name}",
        unit="step",
        disable=not progress or run.rank != 0,
    )
    run.model.train()
    epoch = 0
    while len(losses) < run.steps:
        if run.sampler is not None:
            run.sampler.set_epoch(epoch)
        epoch += 1
        # Without loader workers a thread reads ahead, so a step does not wait on the disk.
        for batch in run.loader if run.loader.num_workers else prefetched(run.loader):
            step = len(losses)
            lr = learning_rate(step, run.steps, peak, run.warmup)
            for group in run.optimiser.param_groups:
                group["lr"] = lr
            if augment:
                batch = augment_batch(batch, augment, cell_size, run.aug_generator, run.model.cfg.tcp_cameras)
            loss = run.trained(batch) if run.world > 1 else run.model.loss(batch)
            run.optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(run.model.parameters(), 1.0)
            run.optimiser.step()
            run.ema.update_parameters(run.model)
            losses.append(loss.item())
            if len(losses) == TIMING_STEPS and math.isfinite(max_seconds) and run.resumed is None:
                fits = int(0.97 * max_seconds / ((time.process_time() - start) / TIMING_STEPS))
                if fits < run.steps:  # shorten the schedule to the time budget
                    run.steps = max(fits, TIMING_STEPS + 1)
                    run.warmup = min(run.warmup, run.steps // 10)
                    bar.total = run.steps
            if wandb_run is not None:
                record = {"train/loss": losses[-1], "train/lr": lr}
                if image_every and step % image_every == 0 and "bev_rgb" in batch:
                    record["inputs/bev_rgb"] = bev_images(batch)
                wandb_run.log(record, step=len(losses))
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.3f}")
            if every and len(losses) % every == 0 and len(losses) < run.steps:
                if run.rank == 0:
                    save_resume(
                        run.resume_path,
                        run.key,
                        run.model,
                        run.ema,
                        run.optimiser,
                        losses,
                        run.aug_generator,
                        run.steps,
                        run.cpu_seconds(start),
                    )
                stop_at_the_stop_time(run.out, run.rank, run.world, len(losses), run.steps)
            if len(losses) >= run.steps:
                break
            if run.cpu_seconds(start) > max_seconds:
                bar.close()
                return True  # the time budget is spent: keep what was learnt
    bar.close()
    return False


def _frame_entry(indexes: list[dict], experiment: str) -> dict:
    """The checkpoint's ``bev_frame`` (``frames.frame_record``) from the caches' records; none from caches built
    before they recorded it."""
    records = [idx["bev_frame"] for idx in indexes if "bev_frame" in idx]
    return {"bev_frame": frame_record(records, f"experiment {experiment!r}: ")} if records else {}


def save_run(run: TrainingRun, start: tuple[float, float], stopped_early: bool) -> dict:
    """Write the EMA checkpoint with its lineage, the losses and their plot; returns the run's result."""
    exp, ds, init, losses = run.exp, run.ds, run.init, run.losses
    checkpoint = run.out / "checkpoint.pt"
    save_checkpoint(
        checkpoint,
        run.ema.module.state_dict(),
        run.policy_cfg,
        tasks=ds.tasks,
        key=run.key,
        experiment=str(exp.name),
        steps=len(losses),
        planned_steps=TrainConfig.of(exp).steps,
        weights="ema",
        grid=dict(ds.indexes[0]["grid"]),
        **_frame_entry(ds.indexes, str(exp.name)),
        chunk_spacing=float(ds.indexes[0]["chunk"]["spacing_s"]),
        objects=list(ds.objects),
        caches=[
            {"root": str(r), "config_hash": idx["config_hash"], "aligned_hash": idx["aligned_hash"]}
            for r, idx in zip(run.cache_roots, ds.indexes)
        ],
        init=None
        if init is None
        else {
            "path": init["path"],
            "sha256": init["sha256"],
            "experiment": init.get("experiment"),
            "caches": init.get("caches", []),
        },
    )
    run.resume_path.unlink(missing_ok=True)  # finished: a rerun retrains from scratch, not from a stale state
    write_json(run.out / "losses.json", losses)
    plot_losses(losses, run.out / "loss_curve.png", str(exp.name))
    result = {
        "checkpoint": str(checkpoint),
        "losses": losses,
        "steps": len(losses),
        "stopped_early": stopped_early,
        "resumed_from": len(run.resumed["losses"]) if run.resumed is not None else 0,
        "final_loss": float(np.mean(losses[-max(1, run.steps // 10) :])),
        "seconds": run.cpu_seconds(start[0]),  # CPU time, the budget's clock, across resumes
        "wall_seconds": time.perf_counter() - start[1],
        "samples": len(ds),
        "samples_per_step": int(TrainConfig.of(exp).batch_size),  # over every process (batch_per_process)
        "tasks": ds.tasks,
        "world_size": run.world,
    }
    write_json(run.out / "result.json", {k: v for k, v in result.items() if k != "losses"})
    return result
