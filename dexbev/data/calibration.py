"""Camera calibration import: OpenCV FileStorage YAML, ROS CameraInfo (YAML or message), plain YAML/JSON.

Every format is validated and converted to the project convention (docs/design.md#conventions): OpenCV pinhole
``K`` with pixel centres at integer coordinates, and the camera pose ``T_world_cam`` of an OpenCV
camera frame (x right, y down, z forward). The returned ``Calibration`` records where it came
from and which conversions were applied (``provenance``), and that record travels into the store.

Lens distortion: images and depth are **undistorted once at ingestion** onto the same ``K``
(``undistort_frames``), and the original coefficients are kept in the provenance. Every consumer
downstream (back-projection, the BEV rasteriser, the vertex spectrum, the policy's positional
embedding) is pinhole-only, so undistorting once keeps one camera model everywhere instead of
teaching each consumer about distortion. Depth is remapped with nearest-neighbour sampling, which
never blends the depths of a foreground and a background surface into a point between them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from dexbev.geometry.camera import R_GL_CV, check_intrinsics
from dexbev.geometry.se3 import check_transform, invert_transform


@dataclass
class Calibration:
    """One camera's calibration in the OpenCV convention."""

    K: np.ndarray
    dist: np.ndarray | None = None  # OpenCV order (k1, k2, p1, p2[, k3, ...]); None or zeros: none
    image_size: tuple[int, int] | None = None  # (height, width) the calibration was made at
    T_world_cam: np.ndarray | None = None
    provenance: dict = field(default_factory=dict)

    @property
    def distorted(self) -> bool:
        return self.dist is not None and bool(np.any(np.abs(self.dist) > 0))

    def check_size(self, height: int, width: int, where: str) -> None:
        if self.image_size is not None and tuple(self.image_size) != (height, width):
            raise ValueError(
                f"{where}: calibration {self.provenance.get('file', '')} is for "
                f"{self.image_size[1]}x{self.image_size[0]} "
                f"images, but the frames are {width}x{height}"
            )


def load_calibration(path: str | Path, convention: str | None = None) -> Calibration:
    """Read a calibration file; the format is detected from its content."""
    path = Path(path).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"calibration file {path} does not exist")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(
            f"{path}: bad calibration: not a text file (byte {err.start} is not UTF-8); expected OpenCV "
            "FileStorage YAML, ROS CameraInfo YAML, or plain YAML/JSON"
        ) from None
    provenance = {"file": str(path), "sha256": hashlib.sha256(raw).hexdigest()[:16], "conversions": []}
    try:
        if text.lstrip().startswith("%YAML") or "!!opencv-matrix" in text:
            provenance["format"] = "opencv_filestorage"
            calib = _from_opencv_filestorage(path, provenance)
        else:
            data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
            if not isinstance(data, dict):
                raise ValueError("expected a mapping at the top level")
            if "camera_matrix" in data and "distortion_model" in data:
                provenance["format"] = "ros_camera_info_yaml"
                calib = _from_ros_yaml(data, provenance)
            else:
                provenance["format"] = "plain"
                calib = _from_plain(data, provenance, convention)
    except KeyError as err:
        raise ValueError(f"{path}: bad calibration ({provenance.get('format')}): the key {err} is missing") from err
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: bad calibration: invalid YAML: {' '.join(str(err).split())}") from err
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: bad calibration: invalid JSON: {err}") from err
    except (ValueError, TypeError) as err:
        raise ValueError(f"{path}: bad calibration ({provenance.get('format')}): {err}") from err
    return _validated(calib, str(path))


def calibration_from_camera_info(msg, source: str = "CameraInfo") -> Calibration:
    """A ROS 2 ``sensor_msgs/CameraInfo`` message (decoded, e.g. from MCAP) as a ``Calibration``."""
    K = np.asarray(msg.k, np.float64).reshape(3, 3)
    dist = np.asarray(msg.d, np.float64) if len(msg.d) else None
    provenance = {
        "file": source,
        "format": "ros_camera_info_msg",
        "distortion_model": msg.distortion_model,
        "conversions": [],
    }
    _check_distortion_model(msg.distortion_model)
    size = (int(msg.height), int(msg.width)) if msg.height and msg.width else None
    return _validated(Calibration(K, dist, size, None, provenance), source)


def _validated(calib: Calibration, where: str) -> Calibration:
    calib.K = check_intrinsics(calib.K, f"{where} K", tuple(calib.image_size) if calib.image_size else None)
    if calib.T_world_cam is not None:
        calib.T_world_cam = check_transform(calib.T_world_cam, f"{where} extrinsics")
    if calib.dist is not None:
        calib.dist = np.asarray(calib.dist, np.float64).reshape(-1)
        if len(calib.dist) not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(calib.dist)):
            raise ValueError(
                f"{where}: distortion coefficients must be 4, 5, 8, 12 or 14 finite numbers, got {calib.dist}"
            )
    calib.provenance["distortion"] = None if calib.dist is None else calib.dist.tolist()
    return calib


def _check_distortion_model(model: str) -> None:
    if model and model not in ("plumb_bob", "rational_polynomial"):
        raise ValueError(f"distortion model {model!r} is not supported (plumb_bob or rational_polynomial)")


def _matrix(node, rows: int, cols: int, name: str) -> np.ndarray:
    a = np.asarray(node, dtype=np.float64)
    if a.size != rows * cols:
        raise ValueError(f"{name}: expected {rows}x{cols} values, got {a.size}")
    return a.reshape(rows, cols)


def _from_opencv_filestorage(path: Path, provenance: dict) -> Calibration:
    import cv2

    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as err:  # a truncated or malformed file fails inside OpenCV's parser
        raise ValueError(
            f"OpenCV FileStorage could not parse the file (truncated or malformed?): {' '.join(str(err).split())[:300]}"
        ) from None
    if not fs.isOpened():
        raise ValueError("OpenCV could not parse the file")
    try:

        def read(*names):
            for name in names:
                node = fs.getNode(name)
                if node.empty():
                    continue
                if node.isSeq():
                    return np.array([node.at(i).real() for i in range(node.size())])
                m = node.mat()
                if m is not None:
                    return np.asarray(m, np.float64)
            return None

        K = read("camera_matrix", "K", "cameraMatrix")
        if K is None:
            raise KeyError("no camera_matrix")
        dist = read("distortion_coefficients", "dist_coeffs", "D")
        w, h = fs.getNode("image_width").real(), fs.getNode("image_height").real()
        T = read("T_world_cam")
        T_cam_world = read("T_cam_world") if T is None else None
        rvec, tvec = read("rvec"), read("tvec")
    finally:
        fs.release()
    if T is None and T_cam_world is None and rvec is not None and tvec is not None:
        # OpenCV's solvePnP / calibrateCamera pose maps world points into the camera: T_cam_world.
        T_cam_world = np.eye(4)
        T_cam_world[:3, :3] = cv2.Rodrigues(rvec.reshape(3))[0]
        T_cam_world[:3, 3] = tvec.reshape(3)
        provenance["conversions"].append("rvec/tvec (world -> camera) turned into T_cam_world")
    if T is None and T_cam_world is not None:
        T = invert_transform(check_transform(_matrix(T_cam_world, 4, 4, "T_cam_world"), "T_cam_world"))
        provenance["conversions"].append("T_cam_world inverted to T_world_cam")
    size = (int(h), int(w)) if h > 0 and w > 0 else None
    return Calibration(
        _matrix(K, 3, 3, "camera_matrix"),
        None if dist is None else dist.reshape(-1),
        size,
        None if T is None else _matrix(T, 4, 4, "T_world_cam"),
        provenance,
    )


def _from_ros_yaml(data: dict, provenance: dict) -> Calibration:
    if not isinstance(data["camera_matrix"], dict) or "data" not in data["camera_matrix"]:
        raise ValueError(
            "camera_matrix must be a mapping with `rows`, `cols` and `data` (the 9 entries of K, row-major)"
        )
    K = _matrix(data["camera_matrix"]["data"], 3, 3, "camera_matrix")
    _check_distortion_model(data.get("distortion_model", "plumb_bob"))
    provenance["distortion_model"] = data.get("distortion_model")
    d = data.get("distortion_coefficients", {}).get("data")
    size = (int(data["image_height"]), int(data["image_width"])) if "image_height" in data else None
    T = data.get("T_world_cam")
    return Calibration(
        K,
        None if not d else np.asarray(d, np.float64),
        size,
        None if T is None else _matrix(T, 4, 4, "T_world_cam"),
        provenance,
    )


def _from_plain(data: dict, provenance: dict, convention: str | None) -> Calibration:
    """``{K, dist?, width?, height?, T_world_cam | T_cam_world, convention: opencv | opengl}``."""
    if "K" not in data:
        raise KeyError("no K")
    K = _matrix(data["K"], 3, 3, "K")
    T = None
    if "T_world_cam" in data:
        T = _matrix(data["T_world_cam"], 4, 4, "T_world_cam")
    elif "T_cam_world" in data:
        T = invert_transform(check_transform(_matrix(data["T_cam_world"], 4, 4, "T_cam_world"), "T_cam_world"))
        provenance["conversions"].append("T_cam_world inverted to T_world_cam")
    convention = convention or data.get("convention", "opencv")
    if convention not in ("opencv", "opengl"):
        raise ValueError(f"convention must be 'opencv' or 'opengl', got {convention!r}")
    if convention == "opengl" and T is not None:
        T = T.copy()
        T[:3, :3] = T[:3, :3] @ R_GL_CV
        provenance["conversions"].append("OpenGL camera axes (y up, z back) turned to OpenCV (y down, z forward)")
    size = (int(data["height"]), int(data["width"])) if "height" in data and "width" in data else None
    dist = data.get("dist")
    return Calibration(K, None if dist is None else np.asarray(dist, np.float64), size, T, provenance)


def undistort_frames(rgb: np.ndarray, depth: np.ndarray | None, calib: Calibration):
    """Undistort (T, H, W, 3) images (bilinear) and (T, H, W) depth (nearest) onto the same ``K``."""
    import cv2

    h, w = rgb.shape[1:3]
    map_x, map_y = cv2.initUndistortRectifyMap(calib.K, calib.dist, None, calib.K, (w, h), cv2.CV_32FC1)
    out_rgb = np.stack([cv2.remap(im, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT) for im in rgb])
    out_depth = None
    if depth is not None:
        out_depth = np.stack(
            [
                cv2.remap(d, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
                for d in depth
            ]
        )
    return out_rgb, out_depth
