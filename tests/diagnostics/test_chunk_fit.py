"""The chunk-fit diagnostic's error measures against scipy's rotations."""

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from dexbev.diagnostics.chunk_fit import chunk_errors
from dexbev.layout import pack_state


def test_chunk_errors_match_scipy_and_ignore_the_empty_arm_slot():
    rng = np.random.default_rng(3)
    B, M = 4, 5
    R_pred, R_true = Rotation.random(B * M, random_state=1), Rotation.random(B * M, random_state=2)
    p_pred, p_true = rng.normal(size=(B * M, 1, 3)), rng.normal(size=(B * M, 1, 3))
    g_pred, g_true = rng.uniform(size=(B * M, 1)), rng.uniform(size=(B * M, 1))
    pred, mask = pack_state(p_pred, R_pred.as_quat()[:, None], g_pred)
    true, _ = pack_state(p_true, R_true.as_quat()[:, None], g_true)
    pred = torch.tensor(pred, dtype=torch.float32).view(B, M, 20)
    true = torch.tensor(true, dtype=torch.float32).view(B, M, 20)
    pred[..., 10:] = torch.randn(B, M, 10)  # garbage in the empty slot must not count
    out = chunk_errors(pred, true, torch.tensor(np.tile(mask, (B, 1))))

    angle = np.degrees((R_pred.inv() * R_true).magnitude()).reshape(B, M).mean(1)
    position = np.linalg.norm(p_pred - p_true, axis=-1).reshape(B, M).mean(1)
    gripper = np.abs(g_pred - g_true).reshape(B, M).mean(1)
    np.testing.assert_allclose(out["rotation_deg"].numpy(), angle, atol=0.05)
    np.testing.assert_allclose(out["position_m"].numpy(), position, rtol=1e-5)
    np.testing.assert_allclose(out["gripper"].numpy(), gripper, rtol=1e-5)


def test_phase_bins_put_a_carried_object_by_its_horizontal_distance_to_the_target():
    from dexbev.diagnostics.chunk_fit import phase_selections

    # Four samples: far from the cube; holding it 20 cm from the target; holding it 5 cm off; holding it over it.
    tcp = np.array([[0.3, 0.0, 0.1], [0.0, 0.0, 0.12], [0.15, 0.0, 0.12], [0.2, 0.01, 0.15]])
    cube = tcp + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -0.01], [0.0, 0.0, -0.02], [0.0, 0.0, -0.02]])
    cube[0] = [0.0, 0.0, 0.02]
    target = np.array([0.2, 0.0, 0.02])
    objects = np.zeros((4, 18))
    objects[:, :3], objects[:, 9:12] = cube, target
    rows = dict(phase_selections(tcp, objects))
    assert rows["0–3 cm"].tolist() == [False, True, True, True] and rows["≥ 15 cm"].tolist() == [True] + [False] * 3
    assert rows["carried, to target 0–3 cm"].tolist() == [False, False, False, True]  # 1 cm off, 13 cm above
    assert rows["carried, to target 3–8 cm"].tolist() == [False, False, True, False]
    assert rows["carried, to target ≥ 8 cm"].tolist() == [False, True, False, False]
    # One object (Lift): no target rows.
    assert not [label for label, _ in phase_selections(tcp, objects[:, :9]) if label.startswith("carried")]
