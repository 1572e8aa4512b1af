"""Diagnostic: how closely a checkpoint's chunks follow the demos' own chunks, by phase of the task.

    python -m dexbev.diagnostics.chunk_fit <checkpoint> <dataset> [<dataset> ...] \\
        [--storage outputs/result] [--samples 256]

For evenly spaced samples of each dataset's BEV cache, the policy samples a chunk from the sample's own
cached inputs (no simulator), and the first ``--steps`` actions (those evaluation executes before it
replans) are compared with the demo's: the TCP position error, the geodesic rotation error and the
gripper error, per arm in use. The rows are binned by the distance from the TCP to the first object,
so a policy that reaches the cube but misplaces the grasp shows up in the near bins; where the task has a target
(a second object: Stack's cube, pick-and-place's plate), the samples that carry the first object (the TCP within
3 cm of it) are binned again by its horizontal distance to the target, so the placement has rows of its own. A bad
fit here predicts closed-loop failure, as the loss does not; a good one is not enough, since the samples follow
the demos' own states, not the ones the policy drives itself into (``docs/results.md``). Run it on a cache of
demos the checkpoint never trained on (the same dataset config with another ``source.n_episodes`` generates demos
of another seed block) to see how far the fit holds on unseen scenes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from dexbev.data.cache import load_cache_index
from dexbev.data.loader import BevCacheDataset
from dexbev.layout import ARM_DIM, ARM_SLOTS
from dexbev.paths import DatasetPaths, default_storage
from dexbev.policies.flow.cache_inputs import training_fields
from dexbev.policies.flow.checkpoint import load_policy
from dexbev.policies.flow.transforms import rot6d_to_matrix

#: Upper edges (metres) of the TCP-to-object distance bins; the last bin is open.
DISTANCE_BINS = (0.03, 0.08, 0.15)
#: Upper edges (metres) of the carried object's horizontal distance to the target, for the carrying samples.
TARGET_BINS = (0.03, 0.08)
#: Per object in ``object_state``: its position and its rotation as 6D.
OBJECT_DIM = 9


def _bins(values: np.ndarray, edges: tuple[float, ...], what: str, within: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """(label, selection) per bin of ``values`` with upper ``edges`` (the last bin open), inside ``within``."""
    lows, highs = (0.0, *edges), (*edges, np.inf)
    return [
        (
            f"{what}≥ {lo * 100:.0f} cm" if hi == np.inf else f"{what}{lo * 100:.0f}–{hi * 100:.0f} cm",
            within & (values >= lo) & (values < hi),
        )
        for lo, hi in zip(lows, highs)
    ]


def phase_selections(tcp: np.ndarray, objects: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The phase bins of samples with TCP positions ``tcp`` (N, 3) and object states ``objects`` (N, 9 K): by the
    TCP's distance to the first object, then, with a target (K >= 2), the carrying samples (TCP within the first
    bin's 3 cm) by the first object's horizontal distance to the second."""
    every = np.ones(len(tcp), bool)
    to_object = np.linalg.norm(tcp - objects[:, :3], axis=-1)
    rows = _bins(to_object, DISTANCE_BINS, "", every)
    if objects.shape[1] >= 2 * OBJECT_DIM:
        to_target = np.linalg.norm(objects[:, :2] - objects[:, OBJECT_DIM : OBJECT_DIM + 2], axis=-1)
        rows += _bins(to_target, TARGET_BINS, "carried, to target ", to_object < DISTANCE_BINS[0])
    return rows


def chunk_errors(predicted: torch.Tensor, target: torch.Tensor, arm_mask: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-sample mean errors of (B, M, 20) chunks against (B, M, 20) targets over the arms in ``arm_mask`` (B, 2):
    ``position_m`` (Euclidean), ``rotation_deg`` (geodesic angle of R_pred^T R_target) and ``gripper`` (absolute)."""
    B, M, _ = predicted.shape
    p = predicted.float().view(B, M, ARM_SLOTS, ARM_DIM)
    t = target.float().view(B, M, ARM_SLOTS, ARM_DIM)
    w = arm_mask.float()[:, None, :].expand(B, M, ARM_SLOTS)
    R_p, R_t = rot6d_to_matrix(p[..., 3:9]), rot6d_to_matrix(t[..., 3:9])
    cos = ((R_p.transpose(-1, -2) @ R_t).diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0) / 2.0
    per_arm = {
        "position_m": (p[..., :3] - t[..., :3]).norm(dim=-1),
        "rotation_deg": torch.rad2deg(torch.arccos(cos.clamp(-1.0, 1.0))),
        "gripper": (p[..., 9] - t[..., 9]).abs(),
    }
    return {k: (v * w).sum(dim=(1, 2)) / w.sum(dim=(1, 2)).clamp_min(1.0) for k, v in per_arm.items()}


def _model_ids(values: torch.Tensor, names: list[str], model_names) -> torch.Tensor:
    """Dataset-local ids (task, robot) -> the model's ids for the same names."""
    model_names = list(model_names)
    return torch.tensor([model_names.index(names[int(v)]) for v in values], dtype=torch.long)


def fit_by_phase(
    checkpoint: str | Path,
    cache_root: str | Path,
    samples: int = 256,
    steps: int = 8,
    seed: int = 0,
    batch_size: int = 32,
) -> list[dict]:
    """Rows of mean errors (all samples, then per TCP-to-object distance bin) for one cache. A cache without
    object poses (``object_state``, e.g. a real robot's) gives the first row only."""

    model, state = load_policy(checkpoint)
    fields, bev_vertex, embodiment = training_fields(model)
    index = load_cache_index(cache_root)
    has_objects = "object_state" in index["fields"]
    ds = BevCacheDataset(
        [cache_root],
        fields=sorted(set(fields) | ({"object_state"} if has_objects else set())),
        bev_vertex=bev_vertex,
        embodiment=embodiment,
        objects=state.get("objects") or None,  # a state policy reads the slots it trained on
    )
    # The phase bins read the cache's own objects in its order (the first is carried, the second is the target).
    own = [ds.objects.index(o) for o in index.get("objects", [])]
    unknown = sorted(set(ds.tasks) - set(state["tasks"]))
    if unknown:
        raise ValueError(
            f"{cache_root}: tasks {unknown} are not among the checkpoint's {list(state['tasks'])} ({checkpoint})"
        )
    ids = np.linspace(0, len(ds) - 1, min(samples, len(ds))).astype(int)
    generator = torch.Generator().manual_seed(seed)
    errors, tcp, objects = [], [], []
    for start in range(0, len(ids), batch_size):
        batch = [ds[int(i)] for i in ids[start : start + batch_size]]
        obs = {k: torch.stack([s[k] for s in batch]) for k in batch[0]}
        obs["task_id"] = _model_ids(obs["task_id"], ds.tasks, state["tasks"])
        if "embodiment_id" in obs:
            obs["embodiment_id"] = _model_ids(obs["embodiment_id"], ds.robots, model.cfg.embodiments)
        chunk = model.sample({k: v for k, v in obs.items() if k != "actions"}, generator)
        errors.append(chunk_errors(chunk[:, :steps], obs["actions"][:, :steps], obs["arm_mask"]))
        if has_objects:
            tcp.append(obs["proprio"][:, :3].double().numpy())
            objects.append(obs["object_state"].double().view(len(obs["object_state"]), -1, OBJECT_DIM)[:, own].numpy())
    err = {k: torch.cat([e[k] for e in errors]).numpy() for k in errors[0]}
    selections = [("all", np.ones(len(ids), bool))]
    if has_objects:
        selections += phase_selections(np.concatenate(tcp), np.concatenate(objects).reshape(len(ids), -1))
    return [
        {
            "cache": Path(cache_root).name,
            "tcp_to_object": label,
            "samples": int(sel.sum()),
            **{k: float(v[sel].mean()) if sel.any() else float("nan") for k, v in err.items()},
        }
        for label, sel in selections
    ]


def markdown(rows: list[dict]) -> str:
    lines = [
        "| cache | TCP to object | samples | position (cm) | rotation (°) | gripper |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['cache']} | {r['tcp_to_object']} | {r['samples']} | {r['position_m'] * 100:.2f} | "
            f"{r['rotation_deg']:.1f} | {r['gripper']:.3f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("datasets", nargs="+")
    parser.add_argument(
        "--storage", type=Path, default=None, help="storage root (default: DEXBEV_STORAGE or outputs/store)"
    )
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--steps", type=int, default=8, help="actions compared per chunk (evaluation's replan_steps)")
    args = parser.parse_args(argv)
    if not args.checkpoint.is_file():
        parser.error(f"{args.checkpoint}: no such checkpoint")
    torch.set_num_threads(1)
    root = args.storage or default_storage()
    rows = [
        r
        for d in args.datasets
        for r in fit_by_phase(args.checkpoint, DatasetPaths(root, d).cache, args.samples, args.steps)
    ]
    print(f"{args.checkpoint}: first {args.steps} actions of each chunk against the demo's\n")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
