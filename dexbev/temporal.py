"""Speed normalisation of trajectories and spline resampling (paper Appendix B; docs/design.md#conventions).

Each step's normalised duration is ``dt = max(dL / v_std, dtheta / omega_std)`` with
``dL = |p_{t+1} - p_t|`` and ``dtheta = 2 arccos(|<q_{t+1}, q_t>|)``, the maximum over arms. A step
with ``dt < eps`` is near-static: ``static="keep"`` gives it its original duration, ``static="drop"``
removes the frame. In ``drop`` mode displacements are measured from the last *kept* frame, so a slow
creep that never exceeds ``eps`` per step still accumulates and is kept.

Resampling uses a cubic spline for positions, scipy's ``RotationSpline`` for rotations (never a
spline over quaternion components) and linear interpolation for grippers.
"""

from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from dexbev.geometry.se3 import check_quaternion

StaticMode = Literal["keep", "drop"]


def _check_trajectory(timestamps, positions, quaternions):
    t = np.asarray(timestamps, dtype=np.float64)
    p = np.asarray(positions, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"timestamps: expected a 1-D array of at least 2 frames, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"timestamps: frame {int(np.argmin(np.isfinite(t)))} is not finite")
    steps = np.diff(t)
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0))
        raise ValueError(
            f"timestamps are not strictly increasing: frame {bad + 1} at {t[bad + 1]!r} s follows frame {bad} "
            f"at {t[bad]!r} s"
        )
    if p.ndim != 3 or p.shape[0] != len(t) or p.shape[2] != 3:
        raise ValueError(f"positions: expected shape (T={len(t)}, A, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        frame, arm = np.argwhere(~np.isfinite(p).all(axis=-1))[0]
        raise ValueError(f"positions: NaN or inf at frame {frame}, arm {arm}")
    q = np.asarray(quaternions, dtype=np.float64)
    if q.shape != p.shape[:2] + (4,):
        raise ValueError(f"quaternions: expected shape {p.shape[:2] + (4,)} ([x, y, z, w] per arm), got {q.shape}")
    q = check_quaternion(q, "quaternions (index = frame, arm)")
    return t, p, q


def step_durations(positions, quaternions, v_std: float, omega_std: float) -> np.ndarray:
    """Normalised duration of each step between consecutive frames: (T-1,), maximum over arms."""
    dL = np.linalg.norm(np.diff(positions, axis=0), axis=-1)
    dtheta = rotation_angle(quaternions[:-1], quaternions[1:])
    return np.maximum(dL / v_std, dtheta / omega_std).max(axis=-1)


def rotation_angle(q1, q2) -> np.ndarray:
    """``2 arccos(|<q1, q2>|)``: the angle (rad) between unit quaternions; sign-agnostic."""
    dot = np.abs(np.sum(np.asarray(q1) * np.asarray(q2), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def normalize_timeline(
    timestamps, positions, quaternions, v_std: float, omega_std: float, static: StaticMode = "keep", eps: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Speed-normalised times ``tau`` (starting at 0) and the indices ``keep`` of the kept frames.

    ``positions`` is (T, A, 3) metres and ``quaternions`` (T, A, 4) ``[x, y, z, w]`` for A arms;
    ``v_std`` (m/s) and ``omega_std`` (rad/s) are the standard speeds; ``eps`` (s) is the
    near-static threshold on a step's normalised duration.
    """
    if static not in ("keep", "drop"):
        raise ValueError(f"normalize_timeline: unknown static mode {static!r}; expected 'keep' or 'drop'")
    if not (v_std > 0 and omega_std > 0):
        raise ValueError(f"normalize_timeline: v_std and omega_std must be positive, got {v_std}, {omega_std}")
    if not eps > 0:
        raise ValueError(f"normalize_timeline: eps must be positive, got {eps}")
    t, p, q = _check_trajectory(timestamps, positions, quaternions)

    if static == "keep":
        dt = step_durations(p, q, v_std, omega_std)
        dt = np.where(dt < eps, np.diff(t), dt)
        return np.concatenate([[0.0], np.cumsum(dt)]), np.arange(len(t))

    tau, keep = _drop_static(p, q, float(v_std), float(omega_std), float(eps))
    return tau, keep


@nb.njit(cache=True, nogil=True)
def _drop_static(p, q, v_std, omega_std, eps):
    n, arms = p.shape[0], p.shape[1]
    tau = np.empty(n)
    keep = np.empty(n, dtype=np.int64)
    tau[0], keep[0], n_kept = 0.0, 0, 1
    for i in range(1, n):
        last = keep[n_kept - 1]
        dt = 0.0
        for a in range(arms):
            dl = np.sqrt(np.sum((p[i, a] - p[last, a]) ** 2))
            dot = min(abs(np.sum(q[i, a] * q[last, a])), 1.0)
            dt = max(dt, dl / v_std, 2.0 * np.arccos(dot) / omega_std)
        if dt >= eps:
            tau[n_kept] = tau[n_kept - 1] + dt
            keep[n_kept] = i
            n_kept += 1
    return tau[:n_kept].copy(), keep[:n_kept].copy()


def resample(tau, positions, quaternions, grippers, query_times):
    """Positions, quaternions and grippers of A arms at ``query_times`` on the ``tau`` timeline.

    Inputs are (T,), (T, A, 3), (T, A, 4) ``[x, y, z, w]`` and (T, A); outputs are (Q, A, 3),
    (Q, A, 4) unit quaternions and (Q, A). Query times outside ``[tau[0], tau[-1]]`` hold the end
    values (an action chunk running past the end of an episode repeats its final pose).
    """
    tau, p, q = _check_trajectory(tau, positions, quaternions)
    g = np.asarray(grippers, dtype=np.float64)
    if g.shape != p.shape[:2]:
        raise ValueError(f"grippers: expected shape {p.shape[:2]} (frames, arms), got {g.shape}")
    query = np.clip(np.asarray(query_times, dtype=np.float64), tau[0], tau[-1])
    if query.ndim != 1 or not np.all(np.isfinite(query)):
        raise ValueError("query_times: expected a 1-D array of finite times")
    n_arms = p.shape[1]
    out_p = CubicSpline(tau, p, axis=0)(query)
    out_q = np.empty((len(query), n_arms, 4))
    out_g = np.empty((len(query), n_arms))
    for arm in range(n_arms):
        out_q[:, arm] = RotationSpline(tau, Rotation.from_quat(q[:, arm]))(query).as_quat()
        out_g[:, arm] = np.interp(query, tau, g[:, arm])
    return out_p, out_q, out_g
