"""Train a ``BevFlowPolicy`` on BEV caches: the library behind the ``training_run`` assets.

    python -m dexbev.train demo                     # conf/experiment/demo.yaml, caches under outputs/store

Writes ``<out>/checkpoint.pt`` (a plain dict of tensors and config, loadable with
``torch.load(..., weights_only=True)``), ``losses.json`` and ``loss_curve.png``, and logs to wandb
(offline unless ``WANDB_MODE`` says otherwise).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from dexbev.data.loader import BevCacheDataset, make_dataloader
from dexbev.io import atomic_path, write_json
from dexbev.policy import BevFlowPolicy, PolicyConfig


def action_statistics(ds: BevCacheDataset, model: BevFlowPolicy, limit: int = 2048) -> tuple[list[float], list[float]]:
    """Mean and std of the relative, flattened action chunks over (up to ``limit``) training samples."""
    idx = np.linspace(0, len(ds) - 1, min(limit, len(ds))).astype(int)
    acts = torch.stack([ds[int(i)]["actions"] for i in idx]).float()
    prop = torch.stack([ds[int(i)]["proprio"] for i in idx]).float()
    rel = model.relative(acts, prop) * model.action_std + model.action_mean  # un-normalised (identity stats)
    return rel.mean(0).tolist(), rel.std(0).clamp_min(1e-3).tolist()


def train(exp: DictConfig, cache_roots: list[str | Path], out_dir: str | Path, progress: bool = True, wandb_run=None) -> dict:
    """Train for ``exp.train.steps`` steps; returns ``{checkpoint, losses, final_loss, seconds, samples}``."""
    torch.manual_seed(int(exp.train.seed))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ds = BevCacheDataset(cache_roots)
    policy_cfg = PolicyConfig(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in
                                 OmegaConf.to_container(exp.model, resolve=True).items()})
    policy_cfg.n_tasks = len(ds.tasks)
    policy_cfg.chunk_steps = int(ds.indexes[0]["chunk"]["steps"])
    model = BevFlowPolicy(policy_cfg)
    policy_cfg.action_mean, policy_cfg.action_std = action_statistics(ds, model)
    model = BevFlowPolicy(policy_cfg)
    optimiser = torch.optim.AdamW(model.parameters(), lr=float(exp.train.lr), weight_decay=float(exp.train.weight_decay))
    loader = make_dataloader(ds, batch_size=int(exp.train.batch_size), num_workers=int(exp.train.workers), seed=int(exp.train.seed))
    steps, losses, start = int(exp.train.steps), [], time.perf_counter()
    bar = tqdm(total=steps, desc=f"train {exp.name}", unit="step", disable=not progress)
    model.train()
    while len(losses) < steps:
        for batch in loader:
            loss = model.loss(batch)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            optimiser.step()
            losses.append(loss.item())
            if wandb_run is not None:
                wandb_run.log({"train/loss": losses[-1]}, step=len(losses))
            bar.update(1)
            bar.set_postfix(loss=f"{losses[-1]:.3f}")
            if len(losses) >= steps:
                break
    bar.close()
    checkpoint = out / "checkpoint.pt"
    with atomic_path(checkpoint) as tmp:
        torch.save({"state_dict": model.state_dict(), "policy": policy_cfg.to_dict(), "tasks": ds.tasks,
                    "experiment": str(exp.name), "steps": steps}, tmp)
    write_json(out / "losses.json", losses)
    plot_losses(losses, out / "loss_curve.png", str(exp.name))
    return {"checkpoint": str(checkpoint), "losses": losses, "final_loss": float(np.mean(losses[-max(1, steps // 10):])),
            "seconds": time.perf_counter() - start, "samples": len(ds), "tasks": ds.tasks}


def load_policy(checkpoint: str | Path) -> tuple[BevFlowPolicy, dict]:
    """Rebuild the policy from a checkpoint written by ``train`` (safe loading: ``weights_only=True``)."""
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    model = BevFlowPolicy(PolicyConfig.from_dict(state["policy"]))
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
    import sys

    from dexbev.config import load_experiment_config
    from dexbev.data.pipeline import DatasetPaths, default_storage

    args = sys.argv[1:] if argv is None else argv
    exp = load_experiment_config(args[0], args[1:])
    storage = default_storage()
    roots = [DatasetPaths(storage, d).cache for d in exp.datasets]
    result = train(exp, roots, storage / "training" / exp.name)
    print(json.dumps({k: v for k, v in result.items() if k != "losses"}, indent=2))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("WANDB_MODE", "offline")
    raise SystemExit(main())
