"""Diagnostic: how much a policy's input and its chunk change when only the camera moves, along a real episode.

    python -m dexbev.diagnostics.camera_invariance CKPT [CKPT ...] --robot panda \\
        --dataset sim_lift_panda_official_100 \\
        [--seeds 10] [--moved camera|mount] [--out docs/camera_invariance_panda.png]

For each tuning seed (5000 + i: ``dexbev.protocol.TUNING``, disjoint from every demo and evaluation seed)
the scripted expert runs its episode twice: under ``official`` and under ``camera``, where only the third-person
camera moves (or, with ``--moved mount``, under ``mount``, where only the wrist camera moves on the hand).
The camera changes no physics, so both runs pass through the same states (checked). At every ``--steps``-th
step (evaluation's replanning interval) it measures

* the BEV built from each observation two ways, on the checkpoints' grid and the dataset's frame: the plain
  BEV (every camera point, the robot's included; checkpoints before the robot layer read it) and the scene
  BEV (the robot's pixels left out, the robot drawn from its model: ``dexbev.data.robot_layer``). For each, the
  occupancy IoU of the observed cells and the height error on shared cells (``bev_consistency``);
* the share of BEV cells whose colour changed (by more than ``CHANGED_LEVELS`` in a channel; an unobserved cell
  is black): for the plain BEV, the scene BEV and, with a checkpoint that fills unseen cells or draws the robot
  (``model.bev_fill``, ``model.draw_robot``), the BEV as that policy reads it (``bev_input.as_read``);
* for each checkpoint, the chunk from each observation sampled with the same noise. ``camera change`` is
  the mean TCP distance between their first ``--steps`` actions; ``noise spread`` is the same distance
  between two chunks from the ``official`` observation with different noise, how much the chunk varies
  when nothing changes. A policy that reads no image (the privileged-state one) has a camera change of 0.

It prints medians per TCP-to-cube distance (the phases of ``dexbev.diagnostics.chunk_fit``) and writes a picture of
the BEV pairs along the first seed's episode, before (plain) and after (scene BEV; unobserved cells purple, the
robot layer orange)."""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from dexbev.data.checks import load_dataset_config
from dexbev.diagnostics.chunk_fit import DISTANCE_BINS
from dexbev.geometry import BevGrid, bev_consistency
from dexbev.geometry.viz import bev_picture
from dexbev.io import atomic_path
from dexbev.policies.flow.checkpoint import load_policy
from dexbev.policies.flow.observation import PolicyChunks, observation_bev
from dexbev.policies.frames import bev_frame, trained_bev
from dexbev.protocol import TUNING
from dexbev.sim.benchmark import BenchmarkEnv
from dexbev.sim.experts import ScriptedExpert

SEED_BASE = TUNING.start
#: The pair of conditions compared by default: only the third-person camera moves between them.
COMPARED = ("official", "camera")
#: A cell counts as changed where its colour differs by more than this in some channel (of 255).
CHANGED_LEVELS = 32


def _changed(rgb_a: np.ndarray, rgb_b: np.ndarray) -> float:
    """The share of cells whose colour differs by more than ``CHANGED_LEVELS`` in some channel."""
    diff = np.abs(rgb_a.astype(np.int16) - rgb_b.astype(np.int16)).max(axis=-1)
    return float((diff > CHANGED_LEVELS).mean())


def _as_read(chunker, obs: dict, T_world_bev) -> np.ndarray:
    """(R, R, 3) uint8: the BEV colour as ``chunker``'s policy reads it (``bev_input.as_read``)."""
    return chunker.bev_as_read(chunker.observation(obs, T_world_bev))


def _tcp_distance(a: np.ndarray, b: np.ndarray, steps: int) -> float:
    """Mean distance (m) between the first arm's positions of two chunks over their first ``steps`` actions."""
    return float(np.linalg.norm(a[:steps, :3] - b[:steps, :3], axis=-1).mean())


def _expert_path(env, expert, seed: int, condition: str, every: int) -> list[dict]:
    """Copies of the rendered observations at every ``every``-th step of the scripted expert's episode."""
    obs = env.reset(int(seed), condition)
    expert.reset(int(seed))
    path = []
    while env.steps < int(env.spec.horizon):
        for action in np.atleast_2d(expert.act(obs)):  # (1, action_dim) for the scripted expert
            if env.steps % every == 0:
                path.append(copy.deepcopy({k: v for k, v in obs.items() if k != "privileged"}))
            obs, success = env.step(action, render=(env.steps + 1) % every == 0)
            if success:
                return path
    return path


def _tcp_to_object(obs: dict) -> float:
    T_world_tcp = obs["T_world_base"] @ next(iter(obs["T_base_tcp"].values()))  # the first arm
    cube = next(iter(obs["object_poses"].values()))
    return float(np.linalg.norm(T_world_tcp[:3, 3] - cube[:3, 3]))


def camera_invariance(
    checkpoints: list[str | Path],
    robot: str,
    bev: dict,
    seeds: list[int],
    steps: int = 8,
    image_size: tuple[int, int] | None = None,
    task: str = "lift",
    conditions: tuple[str, str] = COMPARED,
) -> dict:
    """Measurements at every ``steps``-th step of the scripted expert's episode of each seed, under ``conditions``
    (a, b): ``{"records": [{seed, step, tcp_to_object_m, bev_plain / bev: BevConsistency dicts, chunks:
    {checkpoint: {camera_change_m, noise_spread_m}}, changed: {bev_plain, bev[, bev_read]}}], "pictures": [(label,
    plain a, plain b, scene a, scene b, read a or None, read b or None)],
    "experiments": {checkpoint: the experiment it was trained by}}``."""

    policies = [(str(c), *load_policy(c)) for c in checkpoints]
    # the grid the policies trained on (evaluation builds the BEV on it), else the dataset's own keys
    grid_cfg = next((s["grid"] for _, _, s in policies if s.get("grid")), bev if "extent" in bev else None)
    if grid_cfg is None:
        raise ValueError("camera_invariance: no checkpoint records a BEV grid and the dataset's bev section has none")
    grid = BevGrid.from_config(grid_cfg)
    out = {
        "records": [],
        "pictures": [],
        "experiments": {c: str(s.get("experiment", Path(c).parent.name)) for c, _, s in policies},
    }
    frames = {str(trained_bev(s, bev)) for _, _, s in policies}
    if len(frames) > 1:
        raise ValueError(f"camera_invariance: the checkpoints were trained in different BEV frames {sorted(frames)}")
    with BenchmarkEnv(task, robot, image_size=image_size) as env:
        frame = bev_frame(trained_bev(policies[0][2], bev))
        expert = ScriptedExpert(task, env.arm_order)
        chunkers = [
            (c, PolicyChunks(m, s["tasks"], s.get("grid"), env.robot, s.get("objects", []))) for c, m, s in policies
        ]
        # the first policy that reads a BEV it changes first (fills, draws the robot into): its input is measured too
        reader = next(
            (
                ch
                for _, ch in chunkers
                if "bev_vertex" in ch.model.inputs and (ch.model.cfg.bev_fill or ch.model.cfg.draw_robot)
            ),
            None,
        )
        for seed in seeds:
            path_a, path_b = (_expert_path(env, expert, seed, c, steps) for c in conditions)
            for k, (a, b) in enumerate(zip(path_a, path_b)):
                _check_same_state(a, b, seed, k * steps, conditions)
                T_a, T_b = frame(a), frame(b)
                plain = [observation_bev(o, T, grid).image for o, T in ((a, T_a), (b, T_b))]
                scene = [observation_bev(o, T, grid, env.robot) for o, T in ((a, T_a), (b, T_b))]
                record = {
                    "seed": int(seed),
                    "step": k * steps,
                    "tcp_to_object_m": _tcp_to_object(a),
                    "bev_plain": bev_consistency(*plain).as_dict(),
                    "bev": bev_consistency(scene[0].image, scene[1].image).as_dict(),
                    "changed": {
                        "bev_plain": _changed(plain[0].rgb, plain[1].rgb),
                        "bev": _changed(scene[0].image.rgb, scene[1].image.rgb),
                    },
                    "chunks": {name: _chunk_change(chunker, a, b, T_a, T_b, k, steps) for name, chunker in chunkers},
                }
                read = [_as_read(reader, o, T) for o, T in ((a, T_a), (b, T_b))] if reader else [None, None]
                if reader:
                    record["changed"]["bev_read"] = _changed(*read)
                out["records"].append(record)
                if seed == seeds[0] and k in {0, len(path_a) // 3, 2 * len(path_a) // 3, len(path_a) - 1}:
                    out["pictures"].append((f"seed {seed}, step {k * steps}", *plain, *scene, *read))
    return out


def _check_same_state(a: dict, b: dict, seed: int, step: int, conditions) -> None:
    same = [np.allclose(a["joint_positions"], b["joint_positions"], atol=1e-9)]
    same += [np.allclose(a[key][n], b[key][n], atol=1e-9) for key in ("T_base_tcp", "object_poses") for n in a[key]]
    if not all(same):
        raise RuntimeError(
            f"seed {seed}, step {step}: the scene differs between {conditions[0]} and {conditions[1]}; the "
            "benchmark must place it, and step it, from the seed alone"
        )


def _chunk_change(chunker, a: dict, b: dict, T_a, T_b, k: int, steps: int) -> dict:
    """The chunk's change between the two observations with the same noise, and its spread with other noise."""
    chunker.reset(k)
    a0 = chunker(a, T_a)
    chunker.reset(k)
    b0 = chunker(b, T_b)
    a1 = chunker(a, T_a)  # the generator has moved on: other noise, same input
    return {"camera_change_m": _tcp_distance(a0, b0, steps), "noise_spread_m": _tcp_distance(a0, a1, steps)}


def _phase(distance: float) -> str:
    edges = (0.0, *DISTANCE_BINS, np.inf)
    i = int(np.searchsorted(DISTANCE_BINS, distance, side="right"))
    return (
        f"{100 * edges[i]:.0f}-{100 * edges[i + 1]:.0f} cm"
        if np.isfinite(edges[i + 1])
        else f"> {100 * edges[i]:.0f} cm"
    )


def markdown(result: dict, labels: dict[str, str] | None = None) -> str:
    """Medians per TCP-to-cube distance bin: the BEV's agreement, then each checkpoint's camera change / noise
    spread."""
    labels = labels or result.get("experiments", {})
    records = result["records"]
    phases = sorted(
        {_phase(r["tcp_to_object_m"]) for r in records},
        key=lambda p: min(r["tcp_to_object_m"] for r in records if _phase(r["tcp_to_object_m"]) == p),
    )
    by_phase = {p: [r for r in records if _phase(r["tcp_to_object_m"]) == p] for p in phases}
    lines = [
        "| TCP to cube | " + " | ".join(phases) + " |",
        "|---|" + "---:|" * len(phases),
        "| steps measured | " + " | ".join(str(len(by_phase[p])) for p in phases) + " |",
    ]
    for key, label in (("bev_plain", "plain BEV (robot's points)"), ("bev", "scene BEV (robot layer)")):
        if all(key in r for r in records):
            ious = [f"{np.median([r[key]['iou'] for r in by_phase[p]]):.2f}" for p in phases]
            lines.append(f"| {label}: observed-cell IoU | " + " | ".join(ious) + " |")
    for key, label in (("bev_plain", "plain BEV"), ("bev", "scene BEV"), ("bev_read", "BEV as the policy reads it")):
        if records and all(key in r.get("changed", {}) for r in records):
            shares = [f"{100 * np.median([r['changed'][key] for r in by_phase[p]]):.1f}%" for p in phases]
            lines.append(f"| {label}: cells whose colour changed | " + " | ".join(shares) + " |")
    for name in records[0]["chunks"] if records else []:
        cells = []
        for p in phases:
            change = np.median([r["chunks"][name]["camera_change_m"] for r in by_phase[p]])
            spread = np.median([r["chunks"][name]["noise_spread_m"] for r in by_phase[p]])
            cells.append(f"{100 * change:.1f} / {100 * spread:.1f}")
        lines.append(f"| {labels.get(name, name)}: camera change / noise spread (cm) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _difference(a, b) -> np.ndarray:
    diff = np.zeros(a.shape + (3,))
    diff[a & ~b] = (0.85, 0.2, 0.2)
    diff[b & ~a] = (0.2, 0.4, 0.9)
    diff[a & b] = (0.8, 0.8, 0.8)
    return diff


def save_pictures(pictures, path: str | Path, conditions: tuple[str, str] = COMPARED) -> None:
    """One row per state: before (the plain BEV under each condition, and where each saw), then after (the scene
    BEV with its robot layer, and where each saw)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = 8 if pictures and pictures[0][5] is not None else 6
    fig, axes = plt.subplots(len(pictures), columns, figsize=(3 * columns, 3 * len(pictures)), squeeze=False)
    for row, (label, plain_a, plain_b, scene_a, scene_b, read_a, read_b) in zip(axes, pictures):
        panels = (
            (bev_picture(plain_a), f"{label}\nbefore: {conditions[0]}"),
            (bev_picture(plain_b), f"before: {conditions[1]}"),
            (
                _difference(plain_a.occupancy, plain_b.occupancy),
                f"before: seen only by red {conditions[0]}, blue {conditions[1]}",
            ),
            (bev_picture(scene_a.image, scene_a.robot_top), f"after: {conditions[0]}"),
            (bev_picture(scene_b.image, scene_b.robot_top), f"after: {conditions[1]}"),
            (
                _difference(scene_a.observed, scene_b.observed),
                f"after: seen only by red {conditions[0]}, blue {conditions[1]}",
            ),
        )
        if read_a is not None:
            panels += ((read_a, f"policy reads: {conditions[0]}"), (read_b, f"policy reads: {conditions[1]}"))
        for ax, (image, title) in zip(row, panels):
            ax.imshow(image)
            ax.set_title(title, fontsize=9)
            ax.axis("off")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)


def main(argv=None) -> int:

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--robot", default="panda")
    parser.add_argument(
        "--dataset", required=True, help="the dataset whose BEV frame, grid and camera size evaluation uses"
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=8, help="actions compared per chunk (evaluation's replan_steps)")
    parser.add_argument("--out", type=Path, default=None, help="picture of the BEV pairs (PNG)")
    parser.add_argument(
        "--moved",
        choices=("camera", "mount"),
        default="camera",
        help="what moves against official: the third-person camera, or the wrist camera's mount on the hand",
    )
    args = parser.parse_args(argv)
    for c in args.checkpoints:
        if not c.is_file():
            parser.error(f"{c}: no such checkpoint")
    torch.set_num_threads(1)
    cfg = load_dataset_config(args.dataset)
    bev = OmegaConf.to_container(cfg.bev, resolve=True)
    size = tuple(cfg.source.image_size) if cfg.source.get("image_size") else None
    seeds = list(range(SEED_BASE, SEED_BASE + args.seeds))
    conditions = ("official", args.moved)
    result = camera_invariance(
        args.checkpoints, args.robot, bev, seeds, args.steps, size, str(cfg.source.get("task", "lift")), conditions
    )
    print(
        f"{args.robot}, {args.dataset}'s BEV, the expert's episodes of seeds {seeds[0]}-{seeds[-1]}, every "
        f"{args.steps} steps, first {args.steps} actions of each chunk; medians\n"
    )
    print(markdown(result))
    if args.out:
        save_pictures(result["pictures"], args.out, conditions)
        print(f"\npictures: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
