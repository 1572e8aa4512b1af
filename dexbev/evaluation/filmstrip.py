"""Look at an evaluation episode: a filmstrip of what each camera saw and the BEV the policy read, every few
replanning steps, and the episode's outcome (how close the TCP came to the object, how high it rose, where it ended
relative to the target). The episode is the evaluation's own: the same checkpoint, cell, frame, controller and seed,
so its outcome is the row ``sim_evaluation`` holds for that seed.

    python -m dexbev.evaluation.filmstrip suite_dexbev --task stack --robot panda --condition camera+layout \\
        --seeds 1003 1007 [--storage outputs/result] [--frames 8] [--gif]

Frames are the observations the policy read (it renders the cameras only when it replans), so a filmstrip costs
about what the episode's evaluation did. Each episode goes to ``<out>/<experiment>__<task>-<robot>-<condition>-<seed>
.png`` (and ``.gif`` with every frame, with ``--gif``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dexbev.io import atomic_path
from dexbev.sim.benchmark import BenchmarkEnv, EpisodeResult, rollout


@dataclass
class Frame:
    step: int
    images: dict[str, np.ndarray]  # camera -> (H, W, 3) uint8, as rendered
    bev: np.ndarray | None = None  # (R, R, 3) uint8: the BEV as the policy read it, on a step it replanned


@dataclass
class RecordingController:
    """A controller for ``rollout`` that keeps every rendered observation's images (and the BEV its policy read)
    and otherwise acts as the controller it wraps."""

    controller: object
    env: BenchmarkEnv
    frames: list[Frame] = field(default_factory=list)

    @property
    def needs_images(self) -> bool:
        return getattr(self.controller, "needs_images", True)

    def reset(self, seed: int):
        self.frames.clear()
        if hasattr(self.controller, "reset"):
            self.controller.reset(seed)

    def act(self, obs: dict):
        action = self.controller.act(obs)
        if obs["images"]:
            chunks = getattr(self.controller, "chunk_source", None)  # PolicyChunks, for DexBEV's policies
            inputs = getattr(chunks, "last_input", None)
            bev = chunks.bev_as_read(inputs) if inputs is not None and "bev_rgb" in inputs else None
            self.frames.append(Frame(self.env.steps, {c: im.copy() for c, im in obs["images"].items()}, bev))
            if chunks is not None:
                chunks.last_input = None  # read once: a later frame without a replan shows no BEV
        return action


def outcome_text(result: EpisodeResult) -> str:
    """The episode's outcome in words, with the numbers ``results.failure_modes`` classifies failures by."""
    parts = [f"{'success' if result.success else 'failure'} after {result.steps} steps"]
    if result.min_tcp_object_m is not None:
        parts.append(f"closest TCP-object {100 * result.min_tcp_object_m:.1f} cm")
        parts.append(f"object rose {100 * max(result.max_object_lift_m, 0.0):.1f} cm")
    if result.final_target_m is not None:
        parts.append(f"ended {100 * result.final_target_m:.1f} cm from its target")
    return ", ".join(parts)


def filmstrip(frames: list[Frame], title: str, path: str | Path, columns: int = 8) -> Path:
    """A PNG of ``columns`` frames spread over the episode (first and last included): one row per camera, and
    the BEV the policy read, where it read one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not frames:
        raise ValueError(f"{path}: no rendered frames to draw (the controller never asked for images)")
    picks = [frames[i] for i in sorted({round(x) for x in np.linspace(0, len(frames) - 1, min(columns, len(frames)))})]
    cameras = list(picks[0].images)
    with_bev = [f for f in frames if f.bev is not None]
    rows = cameras + (["BEV (as the policy read it)"] if with_bev else [])
    fig, axes = plt.subplots(len(rows), len(picks), figsize=(1.9 * len(picks), 1.9 * len(rows) + 0.5), squeeze=False)
    for j, frame in enumerate(picks):
        bev = frame.bev if frame.bev is not None else _nearest_bev(with_bev, frame.step)
        for i, name in enumerate(rows):
            ax = axes[i, j]
            ax.imshow(frame.images[name] if name in frame.images else bev)
            ax.set_xticks([]), ax.set_yticks([])
            if i == 0:
                ax.set_title(f"step {frame.step}", fontsize=8)
            if j == 0:
                ax.set_ylabel(name, fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return path


def _nearest_bev(with_bev: list[Frame], step: int) -> np.ndarray | None:
    return min(with_bev, key=lambda f: abs(f.step - step)).bev if with_bev else None


def write_gif(frames: list[Frame], path: str | Path, fps: int = 5) -> Path:
    """Every frame, the cameras side by side (and the BEV read last, resized to the cameras' height)."""
    import imageio.v2 as imageio
    from PIL import Image

    tiles, bev = [], None
    for frame in frames:
        bev = frame.bev if frame.bev is not None else bev
        row = list(frame.images.values())
        h = row[0].shape[0]
        if bev is not None:
            row.append(np.asarray(Image.fromarray(bev).resize((h, h), Image.NEAREST)))
        tiles.append(np.concatenate(row, axis=1))
    path = Path(path)
    with atomic_path(path) as tmp:
        imageio.mimsave(tmp, tiles, format="GIF", duration=1.0 / fps, loop=0)
    return path


def record(
    job, seed: int, env: BenchmarkEnv | None = None, state: dict | None = None
) -> tuple[EpisodeResult, list[Frame]]:
    """Run the episode ``seed`` of ``job`` (``runner.EvalJob``) as its evaluation does; returns its result and
    its frames. ``state``: the job's checkpoint, read once for several episodes (default: read here)."""
    import torch

    from dexbev.evaluation.runner import job_controller
    from dexbev.policies.checkpoint import read_checkpoint

    torch.set_num_threads(1)
    state = state if state is not None else read_checkpoint(job.checkpoint)
    own = env is None
    env = env or BenchmarkEnv(job.task, job.robot, image_size=job.image_size)
    try:
        recorder = RecordingController(job_controller(job, state, env), env)
        result = rollout(recorder, job.task, job.robot, job.condition, seed, env=env)
        return result, list(recorder.frames)
    finally:
        if own:
            env.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("experiment")
    parser.add_argument("--task", required=True)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--condition", default="official")
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--storage", default="outputs/result", help="where the training and datasets are")
    parser.add_argument(
        "--checkpoint",
        default=None,
        help="default: <storage>/training/<experiment>/checkpoint.pt, else the committed checkpoints/<experiment>/",
    )
    parser.add_argument("--out", default=None, help="default: <storage>/filmstrips")
    parser.add_argument("--frames", type=int, default=8, help="columns of the filmstrip")
    parser.add_argument("--gif", action="store_true", help="also every frame as a GIF")
    args = parser.parse_args(argv)

    from dexbev.config import load_experiment_config
    from dexbev.data.checks import load_dataset_config
    from dexbev.data.stages import dataset_paths
    from dexbev.evaluation.runner import bev_frame_for, eval_jobs
    from dexbev.paths import project_path
    from dexbev.policies.checkpoint import read_checkpoint

    exp = load_experiment_config(args.experiment)
    trained = Path(args.storage) / "training" / args.experiment / "checkpoint.pt"
    committed = project_path(f"checkpoints/{args.experiment}/checkpoint.pt")
    checkpoint = Path(args.checkpoint) if args.checkpoint else trained if trained.is_file() else committed
    if not checkpoint.is_file():
        parser.error(f"{checkpoint}: no checkpoint (neither {trained} nor {committed}; train it, or pass --checkpoint)")

    def bev_for(dataset: str) -> dict:
        cfg = load_dataset_config(dataset)
        return bev_frame_for(cfg, dataset_paths(args.storage, cfg).aligned)

    jobs = [j for j in eval_jobs(exp, str(checkpoint), args.condition, bev_for=bev_for) if j.task == args.task]
    job = next((j for j in jobs if j.robot == args.robot), None)
    if job is None:
        cells = sorted({(j.task, j.robot) for j in eval_jobs(exp, str(checkpoint), args.condition, bev_for=bev_for)})
        parser.error(f"{args.experiment} is not evaluated on {args.task} with {args.robot}; its cells: {cells}")
    out = Path(args.out or Path(args.storage) / "filmstrips")
    out.mkdir(parents=True, exist_ok=True)
    state = read_checkpoint(job.checkpoint)
    with BenchmarkEnv(job.task, job.robot, image_size=job.image_size) as env:
        for seed in args.seeds:
            result, frames = record(replace(job, seeds=(seed,)), seed, env, state)
            name = f"{args.experiment}__{job.task}-{job.robot}-{args.condition.replace('+', '_')}-{seed}"
            title = f"{args.experiment}: {job.task}, {job.robot}, {args.condition}, seed {seed}: {outcome_text(result)}"
            print(filmstrip(frames, title, out / f"{name}.png", args.frames), "-", outcome_text(result))
            if args.gif:
                print(write_gif(frames, out / f"{name}.gif"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
