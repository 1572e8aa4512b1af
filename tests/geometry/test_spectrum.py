import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.geometry import lid_depths, vertex_spectrum


def test_lid_depths_follow_petr():
    d = lid_depths(0.2, 2.0, 4)
    # d_j = d_min + (d_max - d_min) j (j + 1) / (M (M + 1)), j = 0..3, M = 4.
    np.testing.assert_allclose(d, [0.2, 0.2 + 1.8 * 2 / 20, 0.2 + 1.8 * 6 / 20, 0.2 + 1.8 * 12 / 20])
    d = lid_depths(0.1, 3.0, 64)
    assert d[0] == 0.1 and d[-1] < 3.0
    steps = np.diff(d)
    assert np.all(steps > 0) and np.all(np.diff(steps) > 0)  # linearly increasing bins


@pytest.mark.parametrize("args", [(0.0, 1.0, 8), (1.0, 0.5, 8), (0.1, 1.0, 0), (0.1, 1.0, 2.5)])
def test_lid_depths_reject_bad_ranges(args):
    with pytest.raises(ValueError):
        lid_depths(*args)


def test_vertex_spectrum_pixel_by_pixel(rng):
    K = np.array([[210.0, 0.0, 111.5], [0.0, 205.0, 100.0], [0.0, 0.0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=11).as_matrix()
    T[:3, 3] = [0.4, -0.1, 0.9]
    H, W, M = 224, 224, 32
    spec = vertex_spectrum(K, T, H, W, 0.25, 2.5, M)
    assert spec.shape == (H, W, M, 3) and spec.dtype == np.float32
    d = lid_depths(0.25, 2.5, M)
    K_inv = np.linalg.inv(K)
    for v, u in rng.integers(0, [H, W], size=(40, 2)):
        for j in (0, 7, M - 1):
            p_cam = K_inv @ np.array([u, v, 1.0]) * d[j]
            np.testing.assert_allclose(spec[v, u, j], T[:3, :3] @ p_cam + T[:3, 3], atol=1e-5)
    # Every hypothesis of a pixel lies on one ray from the camera centre.
    ray = spec[5, 9] - T[:3, 3]
    unit = ray / np.linalg.norm(ray, axis=1, keepdims=True)
    np.testing.assert_allclose(unit, np.broadcast_to(unit[0], unit.shape), atol=1e-5)
