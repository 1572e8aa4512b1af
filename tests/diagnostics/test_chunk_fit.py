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
