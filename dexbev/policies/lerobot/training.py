"""Training LeRobot's ACT and Diffusion Policy as baselines, the way ``lerobot-train`` does, on our demos.

The experiment's aligned stores are exported once into one LeRobot v3.0 dataset (``dexbev.data.export``: the
model's cameras at its image size, the source's own actions, robosuite's OSC deltas at 20 Hz, as ``action``, and
the task one-hot for multi-task data), kept under ``<storage>/lerobot/<content key>`` and reopened with
``LeRobotDataset`` and the policy's own ``delta_timestamps``. Each step is ``lerobot-train``'s
``update_policy``: LeRobot's pre-processor (normalisation on the dataset's statistics), ``policy.forward``, the
gradient clip, optimiser and scheduler of the policy's own presets; episodes are sampled by LeRobot's
``EpisodeAwareSampler`` where the policy drops the last frames. What differs from ``lerobot-train`` is what a
CPU budget needs: ``train.max_minutes`` of CPU time of the one-threaded process in all (so a machine shared with other
work gives the same steps; the schedule is fitted to it after timing the first steps, and it counts across resumes,
so a long run can go on over several sessions), and resume states every ``train.checkpoint_every`` steps. Under
``torchrun`` (``train.nproc_per_node`` > 1, DDP over gloo on CPUs) each process takes its share of every step's
``train.batch_size`` and of every epoch's samples; the schedule is then steps (``train.max_minutes`` must be unset,
as the processes would each time their own budget), and process 0 writes the outputs.
"""

from __future__ import annotations

import fcntl
import math
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from dexbev.config import TrainConfig, config_hash
from dexbev.data.export import export_lerobot
from dexbev.data.sources.hf_scratch import scratch_hf_cache
from dexbev.data.store import EpisodeStore
from dexbev.io import atomic_path, write_json
from dexbev.policies.frames import frame_record
from dexbev.policies.lerobot.configuration import (
    baseline_config,
    baseline_state,
    make_baseline,
    make_processors,
    save_pretrained,
)
from dexbev.policies.report import plot_losses
from dexbev.policies.runs import (
    EXECUTION_KEYS,
    TIMING_STEPS,
    finished_run,
    load_resume,
    model_identity,
    process_group,
    seconds_of_every_process,
    stop_at_the_stop_time,
)
from dexbev.progress import progress_bar

#: Bumped when the export of a baseline's training data changes what it holds.
EXPORT_FORMAT = 1


def export_key(exp: DictConfig, stores: list[EpisodeStore]) -> str:
    model = exp.model
    return config_hash(
        {
            "format": EXPORT_FORMAT,
            "stores": [s.info.config_hash for s in stores],
            "cameras": list(model.cameras),
            "image_size": list(model.image_size),
        }
    )


def training_dataset(exp: DictConfig, stores: list[EpisodeStore], storage: Path):
    """The experiment's demos as a LeRobot dataset: exported once per content key, then reopened."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

    key = export_key(exp, stores)[:16]
    root = Path(storage) / "lerobot" / key
    repo_id = f"dexbev/baseline_{key}"
    root.parent.mkdir(parents=True, exist_ok=True)
    with open(root.parent / f".{key}.lock", "w") as lock:  # two baselines on the same demos export them once
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (root / "meta" / "info.json").exists():
            cameras, size = list(exp.model.cameras), tuple(exp.model.image_size)
            export_lerobot(stores, root, repo_id, cameras, size, depth=False, action="source")
    meta = LeRobotDatasetMetadata(repo_id, root=root)
    return repo_id, root, meta, LeRobotDataset


def baseline_key(exp: DictConfig, aligned_hashes: list[str]) -> str:
    """A baseline run's identity: its model and training settings and its aligned stores' hashes (which the dataset
    configs give, so a committed checkpoint's key is checked without its data)."""
    train_cfg = {k: v for k, v in OmegaConf.to_container(exp.train, resolve=True).items() if k not in EXECUTION_KEYS}
    return config_hash({"model": model_identity(exp.model), "train": train_cfg, "stores": list(aligned_hashes)})


def train_baseline(
    exp: DictConfig, aligned_roots: list[str | Path], storage: Path, out_dir: str | Path, progress: bool = True,
    wandb_run=None,
) -> dict:  # fmt: skip
    """Train the experiment's LeRobot policy on its aligned stores; returns what ``dexbev.train.train`` returns."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stores = [EpisodeStore(r) for r in aligned_roots]
    frame_record([dict(s.info.bev) for s in stores], f"experiment {exp.name!r}: ")  # one frame, before any step
    key = baseline_key(exp, [s.info.config_hash for s in stores])
    done = finished_run(out, key)
    if done is not None:
        return done
    with scratch_hf_cache(Path(storage) / "work"):  # LeRobotDataset's Arrow copy of the export goes afterwards
        return _train(exp, stores, storage, out, key, progress, wandb_run)


def _train(exp, stores, storage, out: Path, key: str, progress: bool, wandb_run) -> dict:
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.sampler import EpisodeAwareSampler

    settings = TrainConfig.of(exp)
    rank, world = process_group(exp)
    torch.manual_seed(settings.seed)
    repo_id, root, meta, dataset_cls = training_dataset(exp, stores, storage)
    config = baseline_config(OmegaConf.to_container(exp.model, resolve=True), meta.features)
    dataset = dataset_cls(repo_id, root=root, delta_timestamps=resolve_delta_timestamps(config, meta))
    policy = make_baseline(config)
    # find_unused_parameters: a policy's config may leave some of its parameters out of the loss.
    trained = torch.nn.parallel.DistributedDataParallel(policy, find_unused_parameters=True) if world > 1 else policy
    preprocessor, _ = make_processors(config, meta.stats)
    optimiser_preset, scheduler_preset = config.get_optimizer_preset(), config.get_scheduler_preset()
    optimiser = optimiser_preset.build(policy.get_optim_params())
    total = settings.steps
    resume = load_resume(out / "resume.pt", key)
    losses, seconds = [], 0.0
    if resume is not None:
        policy.load_state_dict(resume["policy"])
        optimiser.load_state_dict(resume["optimiser"])
        losses, seconds, total = list(resume["losses"]), float(resume["seconds"]), int(resume["total_steps"])
        torch.set_rng_state(resume["rng"])
    scheduler = _scheduler(scheduler_preset, optimiser, total, len(losses))
    budget = 60.0 * float(settings.max_minutes) if settings.max_minutes else math.inf
    every = int(settings.checkpoint_every or 0)
    bar = progress_bar(
        total=total, initial=len(losses), desc=f"train {exp.name}", unit="step", disable=not progress or rank != 0
    )
    policy.train()
    # The budget is CPU time of the (one-threaded) process, so a machine shared with other work gives the same steps.
    started, wall_started, stopped_early = time.process_time(), time.perf_counter(), False
    while len(losses) < total and not stopped_early:
        seed = settings.seed + len(losses)  # a resumed run reshuffles, seeded by its step
        loader = _loader(dataset, config, settings.batch_per_process(world), seed, EpisodeAwareSampler, rank, world)
        for batch in loader:
            loss, _ = trained(preprocessor(batch))
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), float(optimiser_preset.grad_clip_norm))
            optimiser.step()
            optimiser.zero_grad()
            if scheduler is not None:
                scheduler.step()
            losses.append(_mean_over_processes(loss.detach(), world))
            elapsed = seconds + world * (time.process_time() - started)  # every process's, as process 0's
            if len(losses) == TIMING_STEPS and resume is None and math.isfinite(budget):
                fits = int(0.97 * budget / (elapsed / TIMING_STEPS))
                if fits < total:  # fit the schedule to the time budget
                    total = max(fits, TIMING_STEPS + 1)
                    scheduler = _scheduler(scheduler_preset, optimiser, total, len(losses))
                    bar.total = total
            if wandb_run is not None:
                lr = optimiser.param_groups[0]["lr"]
                wandb_run.log({"train/loss": losses[-1], "train/lr": lr}, step=len(losses))
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.3f}")
            if every and len(losses) % every == 0 and len(losses) < total:
                if rank == 0:
                    _save_resume(out / "resume.pt", key, policy, optimiser, losses, elapsed, total)
                stop_at_the_stop_time(out, rank, world, len(losses), total)
            if len(losses) >= total:
                break
            if elapsed > budget:
                stopped_early = True
                break
    bar.close()
    times = (
        seconds + seconds_of_every_process(time.process_time() - started, world),
        time.perf_counter() - wall_started,
    )
    if rank != 0:
        torch.distributed.barrier()  # process 0 writes the outputs
        return {"checkpoint": str(out / "checkpoint.pt"), "losses": losses, "rank": rank}
    result = _save(exp, out, key, config, policy, meta, stores, losses, total, times, stopped_early, len(dataset))
    if world > 1:
        torch.distributed.barrier()
    return result


def _mean_over_processes(loss: torch.Tensor, world: int) -> float:
    if world > 1:
        loss = loss.clone()
        torch.distributed.all_reduce(loss)
        loss /= world
    return float(loss.item())


def _loader(dataset, config, batch_size: int, seed: int, sampler_cls, rank: int = 0, world: int = 1):
    """One epoch's batches: shuffled by ``seed`` (the same order in every process), this process's every
    ``world``-th sample of it."""
    if hasattr(config, "drop_n_last_frames"):  # as lerobot-train: episode-aware, without the policy's last frames
        torch.manual_seed(seed)  # LeRobot's sampler shuffles with torch's global generator
        order = list(
            sampler_cls(
                dataset.meta.episodes["dataset_from_index"],
                dataset.meta.episodes["dataset_to_index"],
                drop_n_last_frames=config.drop_n_last_frames,
                shuffle=True,
            )
        )
    elif world == 1:  # as before data parallelism: the runs committed so keep their order
        generator = torch.Generator().manual_seed(seed)
        return torch.utils.data.DataLoader(dataset, batch_size=batch_size, shuffle=True, generator=generator)
    else:
        order = torch.randperm(len(dataset), generator=torch.Generator().manual_seed(seed)).tolist()
    share = order[: len(order) // world * world][rank::world]  # equal shares: every process takes as many steps
    if world > 1:
        torch.manual_seed(seed * world + rank)  # the processes' noise and dropout differ, as their samples do
    return torch.utils.data.DataLoader(dataset, batch_size=batch_size, sampler=share, num_workers=0)


def _scheduler(preset, optimiser, total: int, done: int):
    """The preset's scheduler over ``total`` steps, advanced to step ``done`` (a resume, or a refitted schedule)."""
    if preset is None:
        return None
    for group in optimiser.param_groups:  # a refit restarts from the preset's base rates
        group["lr"] = group.get("initial_lr", group["lr"])
    scheduler = preset.build(optimiser, total)
    for _ in range(done):
        scheduler.step()
    return scheduler


def _save_resume(path: Path, key: str, policy, optimiser, losses, seconds: float, total: int) -> None:
    with atomic_path(path) as tmp:
        torch.save(
            {
                "key": key,
                "policy": policy.state_dict(),
                "optimiser": optimiser.state_dict(),
                "losses": torch.tensor(losses, dtype=torch.float64),
                "seconds": float(seconds),
                "total_steps": int(total),
                "rng": torch.get_rng_state(),
            },
            tmp,
        )


def _save(exp, out, key, config, policy, meta, stores, losses, total, times, stopped_early, samples) -> dict:
    seconds, wall = times  # CPU seconds over every session of the run; wall seconds of this session
    checkpoint = out / "checkpoint.pt"
    tasks = sorted({str(e["task"]) for s in stores for e in s.info.episodes})
    record = {
        "family": "lerobot",
        "lerobot": baseline_state(config, policy, meta.stats),
        "key": key,
        "experiment": str(exp.name),
        "steps": len(losses),
        "planned_steps": TrainConfig.of(exp).steps,
        "seconds": float(seconds),
        "tasks": tasks,
        "cameras": list(exp.model.cameras),
        "image_size": list(exp.model.image_size),
        "action": "source",
        "fps": float(meta.fps),
        "datasets": [{"root": str(s.root), "config_hash": s.info.config_hash} for s in stores],
        "bev_frame": frame_record([dict(s.info.bev) for s in stores], f"experiment {exp.name!r}: "),
    }
    with atomic_path(checkpoint) as tmp:
        torch.save(record, tmp)
    save_pretrained(out / "pretrained_model", config, policy, meta.stats)
    (out / "resume.pt").unlink(missing_ok=True)
    write_json(out / "losses.json", losses)
    plot_losses(losses, out / "loss_curve.png", str(exp.name), ylabel=f"LeRobot {config.type} loss")
    result = {
        "checkpoint": str(checkpoint),
        "losses": losses,
        "steps": len(losses),
        "planned_steps": int(total),
        "stopped_early": stopped_early,
        "final_loss": float(np.mean(losses[-max(1, len(losses) // 10) :])),
        "seconds": seconds,
        "wall_seconds_last_session": wall,
        "samples": int(samples),
        "samples_per_step": int(TrainConfig.of(exp).batch_size),  # over every process (batch_per_process)
        "tasks": tasks,
        "world_size": torch.distributed.get_world_size() if torch.distributed.is_initialized() else 1,
    }
    write_json(out / "result.json", {k: v for k, v in result.items() if k != "losses"})
    return result
