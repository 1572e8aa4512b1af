"""The mount augmentation's warp against a closed form: a camera over a plane, moved on its mount, sees the plane
where the moved camera's rays meet it."""

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from dexbev.geometry import aligned_vertex_map, look_at
from dexbev.policies.flow.view_warp import random_mounts, warp_view

H = W = 64
K = np.array([[60.0, 0.0, 31.5], [0.0, 60.0, 31.5], [0.0, 0.0, 1.0]])


def _plane_view(T_bev_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth and vertex map of the plane z = 0 seen by a camera (nothing hit where the ray points up)."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((H, W))], -1) @ T_bev_cam[:3, :3].T
    t = -T_bev_cam[2, 3] / rays[..., 2]
    depth = np.where(t > 0, t, 0.0).astype(np.float32)  # z-depth = t, since the camera-frame rays have z = 1
    return depth, aligned_vertex_map(depth, K, T_bev_cam)


def test_a_moved_mount_sees_the_plane_where_its_own_rays_meet_it():
    T_bev_cam = look_at([0.1, -0.2, 0.5], [0.0, 0.0, 0.0])
    depth, vertex = _plane_view(T_bev_cam)
    # A texture that tells pixels apart: colour from the plane point's position.
    rgb = np.clip(128 + 400 * vertex[..., [0, 1, 0]], 0, 255).astype(np.uint8)
    delta = np.eye(4)
    delta[:3, :3] = Rotation.from_euler("xyz", [4, -3, 8], degrees=True).as_matrix()
    delta[:3, 3] = [0.01, -0.005, 0.008]
    rgb_w, vertex_w, T_w = warp_view(
        torch.from_numpy(rgb)[None],
        torch.from_numpy(vertex)[None],
        torch.from_numpy(K)[None],
        torch.from_numpy(T_bev_cam)[None],
        torch.from_numpy(delta)[None],
    )
    np.testing.assert_allclose(T_w[0].numpy(), T_bev_cam @ delta, atol=1e-12)
    _, expected = _plane_view(T_bev_cam @ delta)
    got = vertex_w[0].numpy()
    seen = np.isfinite(got[..., 0])
    assert seen.mean() > 0.8  # most of the moved view was in the original one
    # Each warped pixel holds an original point near its ray: within two pixels' angle (the source pixels are
    # splatted to the nearest target pixel, and a crack takes its neighbour's point).
    error = np.linalg.norm(got[seen] - expected[seen], axis=-1)
    distance = np.linalg.norm(expected[seen] - (T_bev_cam @ delta)[:3, 3], axis=-1)
    assert np.max(error / distance) < 2.0 / K[0, 0]
    assert np.median(error / distance) < 0.5 / K[0, 0]
    assert np.abs(got[seen][:, 2]).max() < 1e-6  # still on the plane
    assert not np.array_equal(rgb_w[0].numpy(), rgb)


def test_random_mounts_stay_in_their_box():
    T = random_mounts(500, 0.02, 15.0, torch.Generator().manual_seed(0))
    assert torch.all(T[:, :3, 3].abs() <= 0.02) and T[:, :3, 3].abs().max() > 0.019
    angles = Rotation.from_matrix(T[:, :3, :3].numpy()).as_euler("xyz", degrees=True)
    assert np.abs(angles).max() <= 15.0 + 1e-6 and np.abs(angles).max() > 14.5


def test_the_mount_augmentation_moves_only_the_wrist_cameras_it_is_given():
    from dexbev.policies.flow.augment import augment_batch

    T_bev_cam = look_at([0.1, -0.2, 0.5], [0.0, 0.0, 0.0])
    _, vertex = _plane_view(T_bev_cam)
    B = 4
    view = {
        ".rgb": torch.full((B, H, W, 3), 100, dtype=torch.uint8),
        ".vertex": torch.from_numpy(vertex).expand(B, -1, -1, -1).half(),
        ".K": torch.from_numpy(K).float().expand(B, -1, -1),
        ".T_bev_cam": torch.from_numpy(T_bev_cam).float().expand(B, -1, -1),
    }
    batch = {"proprio": torch.zeros(B, 20), **{f"{c}{k}": v for c in ("wrist", "fixed") for k, v in view.items()}}
    mount = {"translation_m": 0.02, "rotation_deg": 15.0, "p": 1.0}
    out = augment_batch(batch, {"mount": mount}, 0.01, torch.Generator().manual_seed(0), tcp_cameras=("wrist",))
    for k in view:
        assert torch.equal(out[f"fixed{k}"], batch[f"fixed{k}"])
    moved = (out["wrist.T_bev_cam"] - batch["wrist.T_bev_cam"]).flatten(1).abs().amax(dim=1)
    assert torch.all(moved > 1e-3)
    assert out["wrist.vertex"].dtype == torch.float16
    kept = augment_batch(batch, {"mount": {**mount, "p": 0.0}}, 0.01, torch.Generator(), tcp_cameras=("wrist",))
    assert torch.equal(kept["wrist.T_bev_cam"], batch["wrist.T_bev_cam"])
