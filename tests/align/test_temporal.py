import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.temporal import normalize_timeline, resample

V, W = 0.1, 0.5  # m/s, rad/s


def line(n, length=0.3, arms=1):
    """A straight 30 cm move with a constant orientation, n frames."""
    p = np.zeros((n, arms, 3))
    p[:, :, 0] = np.linspace(0, length, n)[:, None]
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, arms, 1))
    return p, q


def test_replay_at_another_speed_gives_the_same_tau():
    p, q = line(50)
    slow = np.linspace(0, 10.0, 50)
    fast = np.cumsum(np.r_[0, np.random.default_rng(0).uniform(0.01, 0.05, 49)])  # uneven and faster
    tau_slow, _ = normalize_timeline(slow, p, q, V, W)
    tau_fast, _ = normalize_timeline(fast, p, q, V, W)
    np.testing.assert_allclose(tau_slow, tau_fast)
    assert tau_slow[0] == 0.0
    assert tau_slow[-1] == pytest.approx(0.3 / V)
    # Sampled three times as densely, the path still takes length / v_std.
    p3, q3 = line(148)
    tau3, _ = normalize_timeline(np.arange(148) * 0.01, p3, q3, V, W)
    assert tau3[-1] == pytest.approx(0.3 / V)


def test_rotation_term_and_quaternion_sign():
    n = 20
    angles = np.linspace(0, np.pi / 2, n)
    q = Rotation.from_euler("z", angles[:, None]).as_quat()[:, None, :]
    q_flipped = q * np.where(np.arange(n) % 2, -1.0, 1.0)[:, None, None]  # q and -q alternate
    p = np.zeros((n, 1, 3))
    t = np.arange(n, dtype=float)
    tau, _ = normalize_timeline(t, p, q, V, W)
    tau_flipped, _ = normalize_timeline(t, p, q_flipped, V, W)
    np.testing.assert_allclose(tau, tau_flipped)
    assert tau[-1] == pytest.approx((np.pi / 2) / W)


def test_tau_takes_the_maximum_over_two_arms():
    n = 11
    p = np.zeros((n, 2, 3))
    p[:, 0, 0] = np.linspace(0, 0.1, n)  # arm 0: 1 cm per step
    p[:, 1, 1] = np.r_[np.linspace(0, 0.3, 6), np.full(5, 0.3)]  # arm 1: 6 cm per step, then still
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 2, 1))
    tau, _ = normalize_timeline(np.arange(n, dtype=float), p, q, V, W)
    np.testing.assert_allclose(np.diff(tau), np.r_[np.full(5, 0.06 / V), np.full(5, 0.01 / V)])


def with_pause(p, q, at, frames):
    return np.insert(p, at, np.repeat(p[at : at + 1], frames, 0), 0), np.insert(
        q, at, np.repeat(q[at : at + 1], frames, 0), 0
    )


def test_a_pause_vanishes_under_drop_and_keeps_its_duration_under_keep():
    p, q = line(31)
    tau_ref, _ = normalize_timeline(np.arange(31) * 0.1, p, q, V, W, static="drop")
    pp, qq = with_pause(p, q, 15, 20)
    t = np.arange(len(pp)) * 0.1
    tau_drop, keep = normalize_timeline(t, pp, qq, V, W, static="drop")
    np.testing.assert_allclose(tau_drop, tau_ref)
    assert len(keep) == 31 and np.all(np.diff(keep) > 0)
    tau_keep, keep_all = normalize_timeline(t, pp, qq, V, W, static="keep")
    assert len(keep_all) == len(pp)
    assert tau_keep[-1] == pytest.approx(tau_ref[-1] + 20 * 0.1)  # 20 still steps of 0.1 s each


def test_drop_measures_from_the_last_kept_frame_so_a_creep_survives():
    n = 101
    p = np.zeros((n, 1, 3))
    p[:, 0, 0] = np.linspace(0, 0.01, n)  # 0.1 mm per step: each step alone is near-static
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1, 1))
    tau, keep = normalize_timeline(np.arange(n, dtype=float), p, q, V, W, static="drop", eps=0.005)
    # eps * v_std = 0.5 mm: one frame kept per 0.5 mm of creep (a per-step test would keep only frame 0).
    assert 18 <= len(keep) <= 21
    assert np.all(np.diff(p[keep, 0, 0]) >= 0.5e-3 - 1e-12)
    assert tau[-1] == pytest.approx(p[keep[-1], 0, 0] / V)


def test_resample_splines():
    n = 15
    t = np.linspace(0, 3, n)
    p = np.stack([np.sin(t), np.cos(t), t**2], -1)[:, None, :]
    q = Rotation.from_rotvec(np.stack([t * 0.3, -t * 0.2, t * 0.5], -1)).as_quat()[:, None, :]
    q[1::2] *= -1  # sign flips must not matter
    g = np.clip(t / 3, 0, 1)[:, None]
    query = np.linspace(-0.5, 3.5, 200)
    P, Q, G = resample(t, p, q, g, query)
    assert P.shape == (200, 1, 3) and Q.shape == (200, 1, 4) and G.shape == (200, 1)
    np.testing.assert_allclose(np.linalg.norm(Q, axis=-1), 1.0, atol=1e-12)
    # At the knots the splines pass through the data; outside the range they hold the ends.
    P_k, Q_k, G_k = resample(t, p, q, g, t)
    np.testing.assert_allclose(P_k, p, atol=1e-12)
    assert np.allclose(np.abs(np.sum(Q_k * q, -1)), 1.0)
    np.testing.assert_allclose(P[0], p[0], atol=1e-12)
    np.testing.assert_allclose(G[-1], g[-1])
    # Between knots, positions follow the smooth path, and the gripper is linear.
    mid = (t[:-1] + t[1:]) / 2
    P_m, Q_m, G_m = resample(t, p, q, g, mid)
    np.testing.assert_allclose(P_m[:, 0, 0], np.sin(mid), atol=2e-4)
    np.testing.assert_allclose(G_m[:, 0], (g[:-1, 0] + g[1:, 0]) / 2)
    truth = Rotation.from_rotvec(np.stack([mid * 0.3, -mid * 0.2, mid * 0.5], -1))
    err = (Rotation.from_quat(Q_m[:, 0]) * truth.inv()).magnitude()
    assert err.max() < 1e-3


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(timestamps=[0.0, 0.1, 0.1]), "not strictly increasing"),
        (dict(static="skip"), "unknown static mode"),
        (dict(quaternions=np.zeros((3, 1, 4))), "norm 0"),
        (dict(positions=np.full((3, 1, 3), np.nan)), "NaN"),
    ],
)
def test_bad_trajectories_are_refused(kwargs, message):
    args = dict(
        timestamps=[0.0, 0.1, 0.2], positions=np.zeros((3, 1, 3)), quaternions=np.tile([0, 0, 0, 1.0], (3, 1, 1))
    )
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        normalize_timeline(**args, v_std=V, omega_std=W)
