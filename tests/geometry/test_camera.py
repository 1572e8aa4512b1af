import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.geometry import CameraView, aligned_vertex_map, backproject, check_intrinsics, look_at, scale_intrinsics
from tests.helpers import BOXES, box_scene, random_orbit_cameras, render_scene

K = np.array([[500.0, 0.0, 319.5], [0.0, 480.0, 239.5], [0.0, 0.0, 1.0]])


def test_backproject_closed_form():
    depth = np.full((480, 640), 2.0, np.float32)
    P = backproject(depth, K)
    assert P.shape == (480, 640, 3) and P.dtype == np.float32
    # The principal point (319.5, 239.5) lies between pixels; pixel (u=0, v=0) is up-left of it.
    np.testing.assert_allclose(P[0, 0], [(0 - 319.5) / 500 * 2, (0 - 239.5) / 480 * 2, 2.0], rtol=1e-6)
    np.testing.assert_allclose(P[240, 320], [0.5 / 500 * 2, 0.5 / 480 * 2, 2.0], rtol=1e-6)
    # OpenCV: +u right is +x, +v down is +y.
    assert P[0, 639, 0] > 0 and P[479, 0, 1] > 0


def test_invalid_depth_becomes_nan():
    depth = np.array([[1.0, 0.0, -1.0], [np.nan, np.inf, 0.5]], np.float32)
    P = backproject(depth, np.array([[1.0, 0, 1], [0, 1.0, 0.5], [0, 0, 1]]))
    assert np.isnan(P[[0, 0, 1, 1], [1, 2, 0, 1]]).all()
    assert np.isfinite(P[[0, 1], [0, 2]]).all()


def test_aligned_vertex_map_applies_T_bev_cam(rng):
    R = Rotation.random(random_state=7).as_matrix()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.3, -0.2, 1.1]
    depth = rng.uniform(0.5, 2.0, (4, 5)).astype(np.float32)
    cam = backproject(depth, K).astype(np.float64)
    np.testing.assert_allclose(aligned_vertex_map(depth, K, T), cam @ R.T + T[:3, 3], atol=1e-6)


def test_scale_intrinsics_keeps_pixel_centres():
    K2 = scale_intrinsics(K, (480, 640), (240, 320))
    # Continuous image coordinates scale about the image corner: x' + 0.5 = (x + 0.5) / 2.
    assert K2[0, 2] == pytest.approx((319.5 + 0.5) / 2 - 0.5)
    assert K2[0, 0] == pytest.approx(250.0) and K2[1, 1] == pytest.approx(240.0)


def test_look_at_points_the_optical_axis_at_the_target():
    T = look_at([1.0, 2.0, 1.5], [0.0, 0.0, 0.0])
    z = T[:3, 2]
    np.testing.assert_allclose(z, -np.array([1.0, 2.0, 1.5]) / np.linalg.norm([1.0, 2.0, 1.5]))
    assert T[2, 1] < 0  # image down (+y) points against world up
    np.testing.assert_allclose(np.linalg.det(T[:3, :3]), 1.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(depth=np.zeros((10, 12), np.float32)), "differs from rgb shape"),
        (dict(depth=np.zeros((10, 10), np.uint16)), "integer dtype"),
        (dict(K=np.diag([-1.0, 1.0, 1.0])), "focal lengths must be positive"),
        (dict(T_bev_cam=np.diag([1.0, 2.0, 1.0, 1.0])), "not orthonormal"),
        (dict(T_bev_cam=np.eye(3)), "4x4"),
    ],
)
def test_camera_view_rejects_bad_input_and_names_the_view(kwargs, message):
    args = dict(
        rgb=np.zeros((10, 10, 3), np.uint8), depth=np.ones((10, 10), np.float32), K=np.eye(3), T_bev_cam=np.eye(4)
    )
    args.update(kwargs)
    with pytest.raises(ValueError, match=message) as err:
        CameraView(**args, name="wrist_left")
    assert "wrist_left" in str(err.value)


def test_check_intrinsics_rejects_non_pinhole():
    with pytest.raises(ValueError, match="pinhole"):
        check_intrinsics([[1.0, 0, 0], [0, 1.0, 0], [0.1, 0, 1]])


def test_mujoco_depth_back_projects_onto_known_geometry():
    """Floor points land within 1 mm of z = 0, box tops at their height, every box point on its box."""
    rng = np.random.default_rng(2026)
    width, height = 320, 240
    cams = random_orbit_cameras(rng, 6)
    scene = box_scene(cams, width, height)
    model, frames = render_scene(scene, width, height, segmentation=True)
    floor_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    tops_checked = 0
    for cam, frame in zip(cams, frames):
        # The camera read back from MuJoCo is the one we placed (pose and MuJoCo's fovy -> fy).
        np.testing.assert_allclose(frame.T_world_cam, cam.T_world_cam, atol=1e-6)
        assert frame.K[1, 1] == pytest.approx((height / 2) / np.tan(np.deg2rad(cam.fovy_deg) / 2))
        P = aligned_vertex_map(frame.depth, frame.K, frame.T_world_cam)
        floor = P[frame.segmentation == floor_id]
        assert len(floor) > 1000
        assert np.abs(floor[:, 2]).max() < 1e-3, f"{cam.name}: floor point off z=0"
        for name, (half, (x, y), yaw) in BOXES.items():
            pts = P[frame.segmentation == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)]
            if len(pts) < 50:
                continue  # occluded or out of view from this pose
            R_box = Rotation.from_euler("z", yaw, degrees=True).as_matrix()
            local = (pts - [x, y, half[2]]) @ R_box  # world -> box frame
            on_surface = np.max(np.abs(local) - half, axis=1)
            assert np.abs(on_surface).max() < 1e-3, f"{cam.name}/{name}: point off the box surface"
            inner = (np.abs(local[:, 0]) < half[0] - 3e-3) & (np.abs(local[:, 1]) < half[1] - 3e-3)
            if inner.sum() > 20:
                assert np.abs(pts[inner, 2] - 2 * half[2]).max() < 1e-3, f"{cam.name}/{name}: top not at its height"
                tops_checked += 1
    assert tops_checked >= 10, "too few box tops were visible to check"
