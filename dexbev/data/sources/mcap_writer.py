"""Writing an episode as a ROS 2 MCAP log, the way a robot's recorder would: the other half of
``dexbev.data.sources.mcap``, used by the tests and fixtures to make logs the reader has never seen."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.ros2_msgdefs import MSGDEFS
from dexbev.geometry.se3 import matrix_to_quat

#: A plausible wall-clock epoch, so stamps are non-zero.
T0 = 1_700_000_000.0


def _stamp(t: float) -> dict:
    sec = int(np.floor(t))
    return {"sec": sec, "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def _header(t: float, frame: str) -> dict:
    return {"stamp": _stamp(t), "frame_id": frame}


def _tf(parent: str, child: str, T: np.ndarray, t: float) -> dict:
    q = matrix_to_quat(T[:3, :3])
    return {
        "header": _header(t, parent),
        "child_frame_id": child,
        "transform": {"translation": dict(zip("xyz", T[:3, 3].tolist())), "rotation": dict(zip("xyzw", q.tolist()))},
    }


def _depth_bytes(depth: np.ndarray, encoding: str, width: int) -> tuple[bytes, int]:
    """The depth image as ``16UC1`` millimetres or ``32FC1`` metres, and its row step."""
    if encoding == "16UC1":
        d = np.nan_to_num(depth * 1000.0, nan=0.0, posinf=0.0)
        return np.clip(np.rint(d), 0, 65535).astype(np.uint16).tobytes(), width * 2
    return np.ascontiguousarray(depth, np.float32).tobytes(), width * 4


def _write_camera(
    w: Writer, schemas: dict, cam: str, prefix: str, c: CameraFrames, k: int, tc: float, depth_encoding: str
) -> None:
    """One camera's colour, depth and CameraInfo messages at frame ``k``, stamped ``tc``."""
    h, wd = c.size
    ns = int(round(tc * 1e9))
    frame = f"{cam}_optical"
    w.write_message(
        f"{prefix}/color",
        schemas["Image"],
        {
            "header": _header(tc, frame),
            "height": h,
            "width": wd,
            "encoding": "rgb8",
            "is_bigendian": 0,
            "step": wd * 3,
            "data": c.rgb[k].tobytes(),
        },
        log_time=ns,
    )
    if c.depth is not None:
        data, step = _depth_bytes(c.depth[k], depth_encoding, wd)
        w.write_message(
            f"{prefix}/depth",
            schemas["Image"],
            {
                "header": _header(tc, frame),
                "height": h,
                "width": wd,
                "encoding": depth_encoding,
                "is_bigendian": 0,
                "step": step,
                "data": data,
            },
            log_time=ns,
        )
    K = c.K[k]
    w.write_message(
        f"{prefix}/camera_info",
        schemas["CameraInfo"],
        {
            "header": _header(tc, frame),
            "height": h,
            "width": wd,
            "distortion_model": "plumb_bob",
            "d": [0.0] * 5,
            "k": K.reshape(-1).tolist(),
            "r": np.eye(3).reshape(-1).tolist(),
            "p": np.hstack([K, np.zeros((3, 1))]).reshape(-1).tolist(),
            "binning_x": 0,
            "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
        },
        log_time=ns,
    )


def _gripper_stamps(ep: Episode, k: int, rate: int, phase_s: float) -> list[float]:
    """Episode times of a gripper driver's ``rate`` messages in frame ``k``, the first ``phase_s`` after it."""
    dt = float(np.median(np.diff(ep.timestamps))) if ep.n_frames > 1 else 0.0
    return [float(ep.timestamps[k]) + phase_s + s * dt / rate for s in range(rate)]


def _write_gripper(w: Writer, schemas: dict, topic: str, ep: Episode, robot, tg: float, names, frame: str) -> None:
    """The gripper driver's JointState at episode time ``tg``: the gripper trajectory, linear between frames."""
    state = [np.interp(tg, ep.timestamps, ep.gripper[:, a]) for a in range(len(robot.arms))]
    position = [float(arm.gripper.joint_value(g)) for g, arm in zip(state, robot.arms.values())]
    message = {"header": _header(T0 + tg, frame), "name": names, "position": position, "velocity": [], "effort": []}
    w.write_message(topic, schemas["JointState"], message, log_time=int(round((T0 + tg) * 1e9)))


def write_episode_mcap(
    ep: Episode,
    path: str | Path,
    robot,
    cameras: dict[str, str] | None = None,
    world_frame: str = "world",
    base_frame: str = "base_link",
    camera_offset_s: float = 0.0,
    chunk_size: int = 1 << 20,
    joint_names: dict[str, str] | None = None,
    gripper_topic: str | None = None,
    depth_encoding: str = "32FC1",
    compression: str = "zstd",
    gripper_rate: int = 1,
    gripper_phase_s: float = 0.0,
) -> Path:
    """Write a raw (world-frame) episode as a ROS 2 MCAP log: joint states (with gripper joints), tf,
    per camera colour, depth and CameraInfo, and the task on a JSON channel.

    ``cameras`` maps camera -> topic prefix (default ``/<camera>``); ``camera_offset_s`` stamps the
    camera messages later than the joint states, as real drivers do. ``joint_names`` renames model
    joints the way a lab's driver would (model -> published name), ``gripper_topic`` publishes the
    gripper joints on a JointState topic of their own (as franka_ros does), and ``depth_encoding``
    is ``32FC1`` (metres) or ``16UC1`` (millimetres). ``compression`` is ``zstd`` or ``none``. With a
    ``gripper_topic``, the gripper's driver publishes ``gripper_rate`` messages per frame, the first
    ``gripper_phase_s`` after the frame's stamp, each the episode's gripper trajectory (linear between frames) at
    its own stamp; ``gripper_topic="/joint_states"`` makes it a second publisher on the arm's topic.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cameras = cameras or {c: f"/{c}" for c in ep.cameras}
    rename = joint_names or {}
    arm_names = [rename.get(j, j) for j in robot.joint_names]
    grip_names = [rename.get(arm.gripper.joint, arm.gripper.joint) for arm in robot.arms.values()]
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType[compression.upper()])
        schemas = {k.split("/")[-1]: w.register_msgdef(k, v) for k, v in MSGDEFS.items()}
        # mcap-ros2's Writer wraps an mcap Writer; JSON channels go through that inner writer.
        json_schema = w._writer.register_schema("dexbev/Task", "jsonschema", b'{"type": "object"}')
        task_channel = w._writer.register_channel("/task", "json", json_schema)
        for k in range(ep.n_frames):
            t = T0 + float(ep.timestamps[k])
            ns = int(round(t * 1e9))
            grip = [float(arm.gripper.joint_value(ep.gripper[k, a])) for a, arm in enumerate(robot.arms.values())]
            arm_q = list(map(float, ep.joint_positions[k]))
            if gripper_topic:
                for tg in _gripper_stamps(ep, k, gripper_rate, gripper_phase_s):
                    _write_gripper(w, schemas, gripper_topic, ep, robot, tg, grip_names, base_frame)
                names, q = arm_names, arm_q
            else:
                names, q = arm_names + grip_names, arm_q + grip
            w.write_message(
                "/joint_states",
                schemas["JointState"],
                {"header": _header(t, base_frame), "name": names, "position": q, "velocity": [], "effort": []},
                log_time=ns,
            )
            tc = t + camera_offset_s
            transforms = [_tf(world_frame, base_frame, ep.T_ref_base[k], t)]
            transforms += [_tf(world_frame, f"{cam}_optical", ep.cameras[cam].T_ref_cam[k], tc) for cam in cameras]
            w.write_message("/tf", schemas["TFMessage"], {"transforms": transforms}, log_time=ns)
            w._writer.add_message(
                task_channel, log_time=ns, data=json.dumps({"task": ep.tasks[k]}).encode(), publish_time=ns
            )
            for cam, prefix in cameras.items():
                _write_camera(w, schemas, cam, prefix, ep.cameras[cam], k, tc, depth_encoding)
        w.finish()
    return path


def written_source(
    files, cameras, world_frame: str = "world", base_frame: str = "base_link", tolerance_s: float = 0.01
) -> dict:
    """The dataset config's ``source`` section that reads logs ``write_episode_mcap`` wrote with its default
    topics (``/<camera>/color``, ``/depth``, ``/camera_info``, ``/joint_states``, ``/task``)."""
    return {
        "type": "mcap",
        "files": [str(f) for f in files],
        "world_frame": world_frame,
        "base_frame": base_frame,
        "tolerance_s": tolerance_s,
        "topics": {"joint_states": "/joint_states", "task": "/task"},
        "cameras": {
            c: {"image": f"/{c}/color", "depth": f"/{c}/depth", "camera_info": f"/{c}/camera_info"} for c in cameras
        },
    }
