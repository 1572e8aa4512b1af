"""Temporal alignment of an episode over ``dexbev.temporal``, with the statistics it is judged by.

An action chunk of ``M`` steps covers a path whose length should not depend on how fast the
operator happened to move. ``chunk_cv`` measures that: the coefficient of variation (std / mean)
of chunk path lengths, over every chunk start. Before alignment a chunk is ``M`` consecutive raw
frames; after, ``M`` steps of ``spacing`` seconds of normalised time, sampled from the spline.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from dexbev.data.episode import CameraFrames, Episode
from dexbev.temporal import normalize_timeline


def _path_lengths(p: np.ndarray) -> np.ndarray:
    """(C, M+1, A, 3) chunk waypoints -> (C,) path length, the maximum over arms."""
    return np.linalg.norm(np.diff(p, axis=1), axis=-1).sum(axis=1).max(axis=-1)


def raw_chunk_lengths(positions: np.ndarray, steps: int) -> np.ndarray:
    """Path length of every window of ``steps`` consecutive raw steps."""
    n = len(positions)
    if n <= steps:
        return _path_lengths(positions[None])
    idx = np.arange(n - steps)[:, None] + np.arange(steps + 1)[None]
    return _path_lengths(positions[idx])


def normalised_chunk_lengths(tau: np.ndarray, positions: np.ndarray, steps: int, spacing: float) -> np.ndarray:
    """Path length of the chunk starting at each frame, sampled every ``spacing`` s of normalised time."""
    spline = CubicSpline(tau, positions, axis=0)
    query = np.clip(tau[:, None] + spacing * np.arange(steps + 1)[None], tau[0], tau[-1])
    lengths = _path_lengths(spline(query.reshape(-1)).reshape(len(tau), steps + 1, *positions.shape[1:]))
    full = tau + spacing * steps <= tau[-1]  # chunks that run past the end are shorter by construction
    return lengths[full] if full.any() else lengths


def coefficient_of_variation(x: np.ndarray) -> float:
    x = np.asarray(x, np.float64)
    mean = x.mean() if len(x) else 0.0
    return float(x.std() / mean) if mean > 0 else float("nan")


def align_timeline(ep: Episode, temporal, chunk_steps: int, chunk_spacing: float) -> tuple[Episode, dict]:
    """Speed-normalise an episode whose ``tcp_pose`` is in the BEV frame; returns it with ``tau`` and stats.

    With ``static: drop`` the near-static frames are removed from every per-frame field.
    """
    p, q = ep.tcp_pose[..., :3], ep.tcp_pose[..., 3:]
    tau, keep = normalize_timeline(
        ep.timestamps, p, q, float(temporal.v_std), float(temporal.omega_std), str(temporal.static), float(temporal.eps)
    )
    stats = {
        "frames_before": ep.n_frames,
        "frames_dropped": int(ep.n_frames - len(keep)),
        "duration_before_s": float(ep.timestamps[-1] - ep.timestamps[0]),
        "duration_after_s": float(tau[-1]),
        "chunk_lengths_before": raw_chunk_lengths(p, chunk_steps),
        "chunk_lengths_after": normalised_chunk_lengths(tau, p[keep], chunk_steps, chunk_spacing),
    }
    stats["chunk_cv_before"] = coefficient_of_variation(stats["chunk_lengths_before"])
    stats["chunk_cv_after"] = coefficient_of_variation(stats["chunk_lengths_after"])
    out = select_frames(ep, keep)
    out.tau = tau
    return out, stats


def select_frames(ep: Episode, keep: np.ndarray) -> Episode:
    """The episode restricted to frames ``keep`` (all per-frame fields)."""
    if len(keep) == ep.n_frames:
        return ep

    def sub(a):
        return None if a is None else a[keep]

    cameras = {
        name: CameraFrames(c.rgb[keep], sub(c.depth), c.K[keep], c.T_ref_cam[keep]) for name, c in ep.cameras.items()
    }
    return Episode(
        index=ep.index,
        timestamps=ep.timestamps[keep],
        tasks=[ep.tasks[i] for i in keep],
        gripper=ep.gripper[keep],
        cameras=cameras,
        joint_positions=sub(ep.joint_positions),
        tcp_pose=sub(ep.tcp_pose),
        T_ref_base=sub(ep.T_ref_base),
        action=sub(ep.action),
        tau=sub(ep.tau),
        object_pose=sub(ep.object_pose),
        meta=dict(ep.meta),
    )
