"""Calibration import against files written by OpenCV itself and closed-form conventions."""

import json

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from dexbev.data.calibration import calibration_from_camera_info, load_calibration, undistort_frames

K = np.array([[420.0, 0.0, 319.5], [0.0, 421.0, 239.5], [0.0, 0.0, 1.0]])
DIST = np.array([-0.21, 0.05, 0.001, -0.0005, 0.0])


def test_opencv_filestorage_written_by_opencv(tmp_path):
    rvec = np.array([0.3, -0.2, 0.1])
    tvec = np.array([0.1, 0.2, 1.5])
    path = tmp_path / "cam.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", DIST.reshape(1, 5))
    fs.write("rvec", rvec.reshape(3, 1))
    fs.write("tvec", tvec.reshape(3, 1))
    fs.release()
    calib = load_calibration(path)
    np.testing.assert_allclose(calib.K, K)
    np.testing.assert_allclose(calib.dist, DIST)
    assert calib.image_size == (480, 640)
    # OpenCV's rvec/tvec map world points into the camera: x_cam = R x_world + t.
    R = Rotation.from_rotvec(rvec).as_matrix()
    p_world = np.array([0.2, -0.1, 0.4])
    p_cam = R @ p_world + tvec
    np.testing.assert_allclose(calib.T_world_cam[:3, :3] @ p_cam + calib.T_world_cam[:3, 3], p_world, atol=1e-12)
    assert calib.provenance["format"] == "opencv_filestorage"
    assert any("rvec" in c for c in calib.provenance["conversions"])


def test_ros_camera_info_yaml_and_message(tmp_path):
    data = {
        "image_width": 640,
        "image_height": 480,
        "camera_name": "front",
        "camera_matrix": {"rows": 3, "cols": 3, "data": K.reshape(-1).tolist()},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": DIST.tolist()},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": np.eye(3).reshape(-1).tolist()},
        "projection_matrix": {"rows": 3, "cols": 4, "data": np.hstack([K, np.zeros((3, 1))]).reshape(-1).tolist()},
    }
    path = tmp_path / "front.yaml"
    path.write_text(yaml.safe_dump(data))
    calib = load_calibration(path)
    np.testing.assert_allclose(calib.K, K)
    np.testing.assert_allclose(calib.dist, DIST)
    assert calib.provenance["format"] == "ros_camera_info_yaml" and calib.T_world_cam is None

    class Msg:  # the fields of a decoded sensor_msgs/CameraInfo
        k, d, distortion_model, width, height = K.reshape(-1).tolist(), DIST.tolist(), "plumb_bob", 640, 480

    from_msg = calibration_from_camera_info(Msg())
    np.testing.assert_allclose(from_msg.K, calib.K)
    np.testing.assert_allclose(from_msg.dist, calib.dist)


def test_plain_json_with_an_opengl_camera(tmp_path):
    # An OpenGL camera at height 1 m looking straight down (its -z is the world's -z).
    T_world_gl = np.eye(4)
    T_world_gl[2, 3] = 1.0
    path = tmp_path / "cam.json"
    path.write_text(
        json.dumps(
            {"K": K.tolist(), "T_world_cam": T_world_gl.tolist(), "convention": "opengl", "width": 640, "height": 480}
        )
    )
    calib = load_calibration(path)
    # In OpenCV axes the optical axis (+z) points down and image y (down) is the world's -y.
    np.testing.assert_allclose(calib.T_world_cam[:3, 2], [0, 0, -1])
    np.testing.assert_allclose(calib.T_world_cam[:3, 1], [0, -1, 0])
    assert "OpenGL" in calib.provenance["conversions"][0]


def test_non_rigid_rotation_is_refused_with_the_file_named(tmp_path):
    T = np.eye(4)
    T[:3, :3] *= 1.05  # a scaled "rotation"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"K": K.tolist(), "T_world_cam": T.tolist()}))
    with pytest.raises(ValueError, match=r"bad.yaml.*not orthonormal"):
        load_calibration(path)


def test_non_positive_focal_length_is_refused(tmp_path):
    bad = K.copy()
    bad[0, 0] = -1
    path = tmp_path / "k.yaml"
    path.write_text(yaml.safe_dump({"K": bad.tolist()}))
    with pytest.raises(ValueError, match="focal lengths must be positive"):
        load_calibration(path)


def test_undistortion_moves_pixels_where_opencv_says(tmp_path):
    h, w = 480, 640
    calib = load_calibration(_plain(tmp_path, dist=DIST.tolist()))
    for u, v in [(150.0, 120.0), (500.0, 380.0), (320.0, 100.0)]:
        img = np.zeros((1, h, w, 3), np.uint8)
        img[0, int(v) - 1 : int(v) + 2, int(u) - 1 : int(u) + 2] = 255
        depth = np.full((1, h, w), 2.0, np.float32)
        out, out_depth = undistort_frames(img, depth, calib)
        expected = cv2.undistortPoints(np.array([[[u, v]]]), K, DIST, P=K)[0, 0]
        ys, xs = np.nonzero(out[0, :, :, 0] > 64)
        assert abs(xs.mean() - expected[0]) < 1.0 and abs(ys.mean() - expected[1]) < 1.0
        assert set(np.unique(out_depth)) <= {0.0, 2.0}  # nearest: no blended depths


def _plain(tmp_path, **extra):
    path = tmp_path / "plain.yaml"
    path.write_text(yaml.safe_dump({"K": K.tolist(), **extra}))
    return path
