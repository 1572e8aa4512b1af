"""What a training run shows people: the loss curve, and BEV inputs for wandb."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dexbev.io import atomic_path


def bev_images(batch: dict, n: int = 4) -> list:
    """The first ``n`` BEV images of a batch as wandb images."""
    import wandb

    return [wandb.Image(img.numpy(), caption=f"sample {i}") for i, img in enumerate(batch["bev_rgb"][:n])]


def plot_losses(losses: list[float], path: Path, title: str, ylabel: str = "flow-matching loss") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(losses, lw=0.8, alpha=0.5, label="loss")
    k = max(1, len(losses) // 20)
    if len(losses) > k:
        smooth = np.convolve(losses, np.ones(k) / k, mode="valid")
        ax.plot(np.arange(k - 1, len(losses)), smooth, lw=1.8, label=f"mean of {k}")
    ax.set(xlabel="step", ylabel=ylabel, title=f"{title}: training loss", yscale="log")
    ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path
