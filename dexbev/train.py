"""Train a ``FlowPolicy`` on BEV caches: the library behind the ``training_run`` assets.

    python -m dexbev.train demo                     # conf/experiment/demo.yaml, caches under outputs/store
    torchrun --standalone --nproc-per-node 2 -m dexbev.train demo    # data-parallel (DDP), one process per GPU/core

Under ``torchrun`` (``WORLD_SIZE`` > 1) each process trains on its shard of every epoch
(``DistributedSampler``), gradients are averaged by DDP (gloo on CPU, NCCL on GPUs), and rank 0
writes the outputs. The ``training_run`` asset launches exactly this when ``train.nproc_per_node`` > 1.

Writes ``<out>/checkpoint.pt`` (a plain dict of tensors and config, loadable with
``torch.load(..., weights_only=True)``), ``losses.json`` and ``loss_curve.png``, and logs the loss, the
learning rate and a few (augmented) BEV inputs to wandb (offline unless ``WANDB_MODE`` says otherwise).

Every ``train.checkpoint_every`` steps it writes ``<out>/resume.pt`` (weights, EMA, optimiser, step,
losses, random states; also ``weights_only``-loadable). A rerun with the same model, training settings
and caches continues from it: the weights, EMA, optimiser and LR schedule exactly, the data order from a
fresh shuffle seeded by the saved step. ``train.init_checkpoint`` starts from a checkpoint of
``train`` instead of from scratch (fine-tuning): its policy config and normalisation are kept, and the new
checkpoint's lineage names it (path, sha256, and the caches it was trained on). ``train.max_minutes`` is a time budget: after timing the first
``TIMING_STEPS`` steps, a run that would overrun it shortens its schedule (the cosine decay then ends at
the budget; the checkpoint records the steps done and ``planned_steps``), and it stops at the budget in any case.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from dexbev.config import config_hash
from dexbev.data.cache import load_cache_index
from dexbev.data.loader import BevCacheDataset, make_dataloader
from dexbev.io import atomic_path, write_json
from dexbev.policy import FlowPolicy, PolicyConfig
from dexbev.policy.augment import augment_batch

TIMING_STEPS = 50
#: Training settings that change how a run executes, not what it computes (left out of the resume key).
EXECUTION_KEYS = ("workers", "nproc_per_node", "checkpoint_every", "max_minutes", "log_images_every")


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


def policy_config(exp: DictConfig, indexes: list[dict]) -> PolicyConfig:
    """The experiment's model config, completed from the caches: tasks, chunk length, object state size and,
    for the token encoder, the cameras (which have depth), the view size and the RoI of the BEV grid."""
    knobs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in OmegaConf.to_container(exp.model, resolve=True).items()}
    first = indexes[0]
    fields, grid, cameras = first["fields"], first["grid"], first["cameras"]
    for idx in indexes[1:]:
        if idx["grid"] != grid and knobs.get("encoder") in ("bev", "dexbev") and knobs.get("bev", True):
            raise ValueError(f"caches '{first['name']}' and '{idx['name']}' have different BEV grids ({grid} vs "
                             f"{idx['grid']}); a BEV policy trains on one grid")
        if idx["cameras"] != cameras and knobs.get("encoder") == "dexbev" and knobs.get("views", True):
            raise ValueError(f"caches '{first['name']}' and '{idx['name']}' have different cameras "
                             f"({sorted(cameras)} vs {sorted(idx['cameras'])}); a view-token policy needs the same set")
    chosen = knobs.pop("cameras", None) or tuple(cameras)  # model.cameras: a subset of the cache's views as tokens
    missing = [c for c in chosen if c not in cameras]
    if missing:
        raise ValueError(f"experiment '{exp.get('name')}': model.cameras names {missing}, which cache '{first['name']}' "
                         f"does not hold (it has {sorted(cameras)})")
    half = float(grid["extent"]) / 2
    tasks = tuple(sorted({t for idx in indexes for t in idx["tasks"]}))  # the loader's order (BevCacheDataset.tasks)
    return PolicyConfig(
        **knobs, n_tasks=len(tasks), chunk_steps=int(first["chunk"]["steps"]),
        object_dim=int(fields["object_state"]["shape"][0]) if "object_state" in fields else 0,
        tasks=tasks, cameras=tuple(chosen), embodiments=tuple(sorted({idx["robot"] for idx in indexes})),
        depth_cameras=tuple(c for c in chosen if cameras[c]["depth"]),
        view_size=tuple(cameras[chosen[0]]["size"]) if chosen else (128, 128),
        roi_bounds=((-half, half), (-half, half), (float(grid["z_min"]), float(grid["z_max"]))),
    )


def training_fields(model: FlowPolicy) -> tuple[list[str], bool, bool]:
    """The cache fields a policy trains on, and whether the loader builds the BEV vertex map and the embodiment id."""
    inputs = set(model.inputs)
    vertex, embodiment = "bev_vertex" in inputs, "embodiment_id" in inputs
    fields = (inputs - {"bev_vertex", "embodiment_id"}) | {"actions", "arm_mask", "task_id", "proprio"} | ({"bev_height"} if vertex else set())
    return sorted(fields), vertex, embodiment


def train(exp: DictConfig, cache_roots: list[str | Path], out_dir: str | Path, progress: bool = True, wandb_run=None) -> dict:
    """Train for ``exp.train.steps`` steps; returns ``{checkpoint, losses, final_loss, seconds, samples}``.

    AdamW with linear warmup and cosine decay, gradient clipping, and an exponential moving average of
    the weights (``train.ema_decay``) that is what the checkpoint holds for evaluation. A finished run in
    ``out_dir`` with the same model, training settings and caches is returned as it is (``reused``), so
    rerunning the graph after its training finished does not train again.
    """
    torch.manual_seed(int(exp.train.seed))
    rank, world = int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    indexes = [load_cache_index(r) for r in cache_roots]
    done = finished_run(out, resume_key(exp, indexes))
    if done is not None:
        return done
    policy_cfg = policy_config(exp, indexes)
    init = initial_checkpoint(exp, policy_cfg)
    if init is not None:
        policy_cfg = PolicyConfig.from_dict(init["policy"])
    fields, bev_vertex, embodiment = training_fields(FlowPolicy(policy_cfg))
    ds = BevCacheDataset(cache_roots, fields=fields, bev_vertex=bev_vertex, embodiment=embodiment)
    if init is None:
        for key, value in fit_statistics(ds, FlowPolicy(policy_cfg)).items():
            setattr(policy_cfg, key, value)
    model = FlowPolicy(policy_cfg)
    if init is not None:
        model.load_state_dict(init["state_dict"])
    ema = torch.optim.swa_utils.AveragedModel(
        model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(float(exp.train.get("ema_decay", 0.999))))
    trained = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    peak = float(exp.train.lr)
    optimiser = torch.optim.AdamW(model.parameters(), lr=peak, weight_decay=float(exp.train.weight_decay))
    sampler = torch.utils.data.DistributedSampler(ds, world, rank, seed=int(exp.train.seed)) if world > 1 else None
    loader = make_dataloader(ds, batch_size=int(exp.train.batch_size), num_workers=int(exp.train.workers), seed=int(exp.train.seed),
                             sampler=sampler)
    steps, losses, start, epoch = int(exp.train.steps), [], time.perf_counter(), 0
    warmup = int(exp.train.get("warmup_steps", min(500, steps // 10)))
    augment = OmegaConf.to_container(exp.train.augment, resolve=True) if exp.train.get("augment") else {}
    grid = ds.indexes[0]["grid"]
    cell_size = float(grid["extent"]) / int(grid["resolution"])
    aug_generator = torch.Generator().manual_seed(int(exp.train.seed) + 1)
    every = int(exp.train.get("checkpoint_every", 500) or 0)
    max_seconds = 60.0 * float(exp.train.max_minutes) if exp.train.get("max_minutes") else math.inf
    image_every = int(exp.train.get("log_images_every", 1000) or 0)
    resume_path, key = out / "resume.pt", resume_key(exp, ds.indexes)
    resumed = load_resume(resume_path, key)
    if resumed is not None:
        model.load_state_dict(resumed["model"])
        ema.load_state_dict(resumed["ema"])
        optimiser.load_state_dict(resumed["optimiser"])
        losses = list(resumed["losses"])
        torch.set_rng_state(resumed["rng"])
        aug_generator.set_state(resumed["aug_rng"])
        loader.generator.manual_seed(int(exp.train.seed) + len(losses))
        steps = int(resumed.get("total_steps", steps))
    bar = tqdm(total=steps, initial=len(losses), desc=f"train {exp.name}", unit="step", disable=not progress or rank != 0)
    model.train()
    stopped_early = False
    while len(losses) < steps and not stopped_early:
        if sampler is not None:
            sampler.set_epoch(epoch)
        epoch += 1
        for batch in loader:
            step = len(losses)
            lr = learning_rate(step, steps, peak, warmup)
            for group in optimiser.param_groups:
                group["lr"] = lr
            if augment:
                batch = augment_batch(batch, augment, cell_size, aug_generator)
            loss = trained(batch) if world > 1 else model.loss(batch)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optimiser.step()
            ema.update_parameters(model)
            losses.append(loss.item())
            if len(losses) == TIMING_STEPS and math.isfinite(max_seconds) and resumed is None:
                fits = int(0.97 * max_seconds / ((time.perf_counter() - start) / TIMING_STEPS))
                if fits < steps:  # shorten the schedule to the time budget
                    steps = max(fits, TIMING_STEPS + 1)
                    warmup = min(warmup, steps // 10)
                    bar.total = steps
            if wandb_run is not None:
                record = {"train/loss": losses[-1], "train/lr": lr}
                if image_every and step % image_every == 0 and "bev_rgb" in batch:
                    record["inputs/bev_rgb"] = bev_images(batch)
                wandb_run.log(record, step=len(losses))
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.3f}")
            if rank == 0 and every and len(losses) % every == 0 and len(losses) < steps:
                save_resume(resume_path, key, model, ema, optimiser, losses, aug_generator, steps)
            if len(losses) >= steps:
                break
            if time.perf_counter() - start > max_seconds:
                stopped_early = True  # the time budget is spent: keep what was learnt
                break
    bar.close()
    if world > 1:
        mean = torch.tensor(losses)
        torch.distributed.all_reduce(mean)
        losses = (mean / world).tolist()
        torch.distributed.barrier()
    checkpoint = out / "checkpoint.pt"
    if rank != 0:
        return {"checkpoint": str(checkpoint), "losses": losses, "rank": rank}
    with atomic_path(checkpoint) as tmp:
        torch.save({"state_dict": ema.module.state_dict(), "policy": policy_cfg.to_dict(), "tasks": ds.tasks, "key": key,
                    "experiment": str(exp.name), "steps": len(losses), "planned_steps": int(exp.train.steps), "weights": "ema",
                    "grid": dict(ds.indexes[0]["grid"]),
                    "chunk_spacing": float(ds.indexes[0]["chunk"]["spacing_s"]), "objects": list(ds.indexes[0].get("objects", [])),
                    "caches": [{"root": str(r), "config_hash": idx["config_hash"], "aligned_hash": idx["aligned_hash"]}
                               for r, idx in zip(cache_roots, ds.indexes)],
                    "init": None if init is None else {"path": init["path"], "sha256": init["sha256"],
                                                       "experiment": init.get("experiment"), "caches": init.get("caches", [])}},
                   tmp)
    resume_path.unlink(missing_ok=True)  # finished: a rerun retrains from scratch, not from a stale state
    write_json(out / "losses.json", losses)
    plot_losses(losses, out / "loss_curve.png", str(exp.name))
    result = {"checkpoint": str(checkpoint), "losses": losses, "steps": len(losses), "stopped_early": stopped_early,
              "resumed_from": len(resumed["losses"]) if resumed is not None else 0, "final_loss": float(np.mean(losses[-max(1, steps // 10):])),
              "seconds": time.perf_counter() - start, "samples": len(ds), "tasks": ds.tasks, "world_size": world}
    write_json(out / "result.json", {k: v for k, v in result.items() if k != "losses"})
    return result


def initial_checkpoint(exp: DictConfig, policy_cfg: PolicyConfig) -> dict | None:
    """The checkpoint named by ``train.init_checkpoint`` (relative paths from the project root), checked against
    the policy this experiment would build; None when training starts from scratch."""
    name = exp.train.get("init_checkpoint")
    if not name:
        return None
    path = project_path(name)
    if not path.is_file():
        raise FileNotFoundError(f"train.init_checkpoint: {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=True)
    if "policy" not in state or "state_dict" not in state:
        raise ValueError(f"train.init_checkpoint: {path} is not a checkpoint written by dexbev.train")
    old = state["policy"]
    for knob in ("encoder", "chunk_steps", "object_dim", "state_dim", "frame"):
        if old[knob] != getattr(policy_cfg, knob):
            raise ValueError(f"train.init_checkpoint: {path} has model.{knob} = {old[knob]!r}, this experiment's policy "
                             f"{getattr(policy_cfg, knob)!r}")
    if list(old["tasks"]) != list(policy_cfg.tasks):
        raise ValueError(f"train.init_checkpoint: {path} knows the tasks {old['tasks']}, the caches hold {list(policy_cfg.tasks)}")
    state.update(path=str(name), sha256=file_digest(path))
    return state


def project_path(name: str | Path) -> Path:
    """A path as configs write it: absolute, or relative to the project root."""
    return Path(name) if Path(name).is_absolute() else Path(__file__).resolve().parents[1] / name


def file_digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def finished_run(out: Path, key: str) -> dict | None:
    """The result of a finished run in ``out`` whose checkpoint has ``key``, else None."""
    checkpoint, result = out / "checkpoint.pt", out / "result.json"
    if not (checkpoint.exists() and result.exists() and (out / "losses.json").exists()):
        return None
    if torch.load(checkpoint, map_location="cpu", weights_only=True).get("key") != key:
        return None
    done = json.loads(result.read_text())
    done.update(losses=json.loads((out / "losses.json").read_text()), reused=True)
    return done


def resume_key(exp: DictConfig, indexes: list[dict]) -> str:
    """What a resume state must match: the model, the training settings that change the result, the caches."""
    train_cfg = {k: v for k, v in OmegaConf.to_container(exp.train, resolve=True).items() if k not in EXECUTION_KEYS}
    if train_cfg.get("init_checkpoint"):  # the starting weights by content, not by name
        init = project_path(train_cfg["init_checkpoint"])
        train_cfg["init_checkpoint"] = file_digest(init) if init.is_file() else str(init)
    return config_hash({"model": OmegaConf.to_container(exp.model, resolve=True), "train": train_cfg,
                        "caches": [idx["config_hash"] for idx in indexes]})


def save_resume(path: Path, key: str, model, ema, optimiser, losses: list[float], aug_generator: torch.Generator,
                total_steps: int) -> None:
    with atomic_path(path) as tmp:
        torch.save({"key": key, "total_steps": int(total_steps), "model": model.state_dict(), "ema": ema.state_dict(), "optimiser": optimiser.state_dict(),
                    "losses": torch.tensor(losses, dtype=torch.float64), "rng": torch.get_rng_state(),
                    "aug_rng": aug_generator.get_state()}, tmp)


def load_resume(path: Path, key: str) -> dict | None:
    """The saved state when ``path`` exists and belongs to this run (same ``resume_key``), else None."""
    if not path.exists():
        return None
    state = torch.load(path, map_location="cpu", weights_only=True)
    if state.get("key") != key:
        print(f"{path}: written by a run with other settings or data; training from scratch")
        return None
    state["losses"] = state["losses"].tolist()
    return state


def bev_images(batch: dict, n: int = 4) -> list:
    """The first ``n`` BEV images of a batch as wandb images."""
    import wandb

    return [wandb.Image(img.numpy(), caption=f"sample {i}") for i, img in enumerate(batch["bev_rgb"][:n])]


def train_distributed(exp_name: str, overrides: list[str], cache_roots: list[str | Path], out_dir: str | Path,
                      nproc: int, conf: Path | None = None) -> dict:
    """Run ``train`` under ``torchrun`` with ``nproc`` processes (what the asset does for ``train.nproc_per_node`` > 1)."""
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc-per-node={int(nproc)}", "-m", "dexbev.train",
           exp_name, "--out", str(out_dir), "--caches", ",".join(map(str, cache_roots)), *overrides]
    env = {**os.environ, **({"DEXBEV_CONF_DIR": str(conf)} if conf else {})}
    subprocess.run(cmd, check=True, env=env)
    result = json.loads((Path(out_dir) / "result.json").read_text())
    result["losses"] = json.loads((Path(out_dir) / "losses.json").read_text())
    return result


def load_policy(checkpoint: str | Path) -> tuple[FlowPolicy, dict]:
    """Rebuild the policy from a checkpoint written by ``train`` (safe loading: ``weights_only=True``)."""
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    model = FlowPolicy(PolicyConfig.from_dict(state["policy"]))
    model.load_state_dict(state["state_dict"])
    return model.eval(), state


def plot_losses(losses: list[float], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(losses, lw=0.8, alpha=0.5, label="loss")
    k = max(1, len(losses) // 20)
    if len(losses) > k:
        smooth = np.convolve(losses, np.ones(k) / k, mode="valid")
        ax.plot(np.arange(k - 1, len(losses)), smooth, lw=1.8, label=f"mean of {k}")
    ax.set(xlabel="step", ylabel="flow-matching loss", title=f"{title}: training loss", yscale="log")
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def main(argv=None) -> int:
    import argparse
    import sys

    from dexbev.config import load_experiment_config
    from dexbev.paths import DatasetPaths, default_storage

    parser = argparse.ArgumentParser(description="Train a policy for an experiment (conf/experiment/<name>.yaml).")
    parser.add_argument("experiment")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default <storage>/training/<experiment>)")
    parser.add_argument("--caches", default=None, help="comma-separated BEV cache folders (default: the experiment's datasets)")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. train.steps=100")
    args = parser.parse_intermixed_args(sys.argv[1:] if argv is None else argv)
    exp = load_experiment_config(args.experiment, args.overrides)
    storage = default_storage()
    roots = args.caches.split(",") if args.caches else [DatasetPaths(storage, d).cache for d in exp.datasets]
    result = train(exp, roots, args.out or storage / "training" / exp.name)
    if int(os.environ.get("RANK", 0)) == 0:
        print(json.dumps({k: v for k, v in result.items() if k != "losses"}, indent=2))
    if torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()
    return 0


if __name__ == "__main__":
    os.environ.setdefault("WANDB_MODE", "offline")
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
