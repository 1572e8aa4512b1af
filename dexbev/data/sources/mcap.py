"""MCAP robot logs: ROS 2 messages (``mcap-ros2-support``) and JSON channels, one episode per file.

    source:
      type: mcap
      files: [logs/*.mcap]           # globs; sorted; file i is episode i
      world_frame: world             # tf frame the poses are expressed in (z up)
      base_frame: base_link          # tf frame of the robot base; null: the base is the world origin
      tolerance_s: 0.02              # a stream's message must lie this close to the reference frame
      time: header                   # header (message stamps) | log (MCAP log time)
      task: "lift the red cube"      # used when no task channel is mapped
      topics:
        joint_states: /joint_states  # sensor_msgs/JointState (or JSON {name, position}); the reference stream
        task: /task                  # JSON {task: "..."}; the latest one at or before each frame
      joint_map: {}                  # model joint <- the driver's name (dexbev.data.sources.mapping)
      gripper: null                  # per arm {joint | topic, index, open, closed}; null: the model's gripper joint
      cameras:
        front: {image: /front/color, depth: /front/depth, camera_info: /front/camera_info, frame: null}

Frames follow the reference stream (``joint_states``): every other stream contributes its message
nearest in time, and a frame where a stream has none within ``tolerance_s`` is dropped (counted
in the episode's ``meta.sync``). Camera poses come from ``/tf`` and ``/tf_static`` (the image
header's ``frame_id``, or ``frame``, is the OpenCV optical frame). Intrinsics and distortion come
from ``CameraInfo`` (a calibration file in the dataset config overrides them).

A truncated file (a crashed recorder) yields its readable prefix with a warning that says how much
was lost; it is read with the non-seeking reader without time ordering (DESIGN.md §4). A file with
nothing readable is an error.
"""

from __future__ import annotations

import glob
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dexbev.data.calibration import Calibration, calibration_from_camera_info
from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.sources.mapping import gripper_sources, joint_indices, joint_map, pick_entry
from dexbev.geometry.se3 import make_transform, quat_to_matrix


class TruncatedLogWarning(UserWarning):
    """An MCAP file ended early; its readable prefix was used."""


@dataclass
class LogMessages:
    """Decoded messages of one file, per topic, as (time in seconds, message) in file order."""

    path: Path
    topics: dict[str, list] = field(default_factory=dict)
    truncated: dict | None = None  # {bytes_read, file_size, messages, error} when the file ended early

    def times(self, topic: str) -> np.ndarray:
        return np.array([t for t, _ in self.topics.get(topic, [])], np.float64)


def _stamp(msg, log_time_ns: int, mode: str) -> float:
    if mode == "header":
        header = getattr(msg, "header", None)
        if header is not None and (header.stamp.sec or header.stamp.nanosec):
            return header.stamp.sec + header.stamp.nanosec * 1e-9
        if isinstance(msg, dict) and "stamp" in msg:
            return float(msg["stamp"])
    return log_time_ns * 1e-9


def read_log(path: str | Path, topics: set[str], time_mode: str = "header") -> LogMessages:
    """Every message of ``topics`` (plus tf) in file order; tolerates truncation (see the module doc)."""
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    size = path.stat().st_size if path.exists() else 0
    if size == 0:
        raise ValueError(f"{path}: {'file is empty' if path.exists() else 'file does not exist'}")
    wanted = set(topics) | {"/tf", "/tf_static"}
    out = LogMessages(path, {t: [] for t in wanted})
    decoders = DecoderFactory()
    count, good = 0, 0
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[decoders], validate_crcs=True)  # a flipped bit stops here
        it = reader.iter_messages(topics=sorted(wanted), log_time_order=False)
        while True:
            try:
                schema, channel, message = next(it)
            except StopIteration:
                break
            except Exception as err:  # the stream ended mid-record, or a chunk is corrupt: keep what was read
                corrupt = "CRC" in type(err).__name__
                out.truncated = {"bytes_read": good, "file_size": size, "messages": count, "corrupt": corrupt,
                                 "error": f"{type(err).__name__}: {err}"}
                break
            good = f.tell()  # the reader has consumed whole records (chunks) up to here
            if channel.message_encoding == "json":
                msg = json.loads(message.data)
            else:
                decode = decoders.decoder_for(channel.message_encoding, schema)
                if decode is None:
                    raise ValueError(f"{path}: topic {channel.topic} has encoding {channel.message_encoding!r}, "
                                     "which is neither ROS 2 CDR nor JSON")
                msg = decode(message.data)
            out.topics[channel.topic].append((_stamp(msg, message.log_time, time_mode), msg))
            count += 1
    if count == 0:
        raise ValueError(f"{path}: no readable messages on {sorted(wanted)}" + (
            f" (the file is truncated or corrupt: {out.truncated['error']})" if out.truncated else ""))
    if out.truncated:
        t = out.truncated
        last = max((m[-1][0] for m in out.topics.values() if m), default=float("nan"))
        first = min((m[0][0] for m in out.topics.values() if m), default=float("nan"))
        t["seconds_read"] = last - first
        what = "a corrupt chunk (CRC mismatch) and everything after it" if t["corrupt"] else "an incomplete record"
        warnings.warn(f"{path}: {'corrupt' if t['corrupt'] else 'truncated'} log; kept {t['messages']} messages "
                      f"({t['seconds_read']:.2f} s) from the first {t['bytes_read']} bytes; the last "
                      f"{t['file_size'] - t['bytes_read']} of {t['file_size']} bytes "
                      f"({100.0 * (1 - t['bytes_read'] / t['file_size']):.0f}%) were {what} and are lost "
                      f"({t['error'] or 'end of file'})", TruncatedLogWarning, stacklevel=2)
    return out


class TfBuffer:
    """``/tf`` and ``/tf_static`` as a tree; ``lookup(target, source, t)`` -> ``T_target_source``."""

    def __init__(self, log: LogMessages):
        self.edges: dict[str, tuple[str, list[float], list[np.ndarray]]] = {}
        for topic in ("/tf_static", "/tf"):
            for t, msg in log.topics.get(topic, []):
                for tr in _get(msg, "transforms"):
                    parent, child = _get(_get(tr, "header"), "frame_id"), _get(tr, "child_frame_id")
                    q = _get(_get(tr, "transform"), "rotation")
                    p = _get(_get(tr, "transform"), "translation")
                    T = make_transform(quat_to_matrix([_get(q, "x"), _get(q, "y"), _get(q, "z"), _get(q, "w")],
                                                      f"{log.path} tf {parent}->{child} quaternion"),
                                       [_get(p, "x"), _get(p, "y"), _get(p, "z")])
                    stamp = -np.inf if topic == "/tf_static" else _stamp(tr, 0, "header") or t
                    entry = self.edges.setdefault(child, (parent, [], []))
                    entry[1].append(stamp)
                    entry[2].append(T)

    def lookup(self, target: str, source: str, t: float, where: str) -> np.ndarray:
        T = np.eye(4)
        frame, seen = source, set()
        while frame != target:
            if frame not in self.edges or frame in seen:
                raise ValueError(f"{where}: no tf chain from '{source}' to '{target}' (stuck at '{frame}')")
            seen.add(frame)
            parent, times, mats = self.edges[frame]
            k = int(np.argmin(np.abs(np.asarray(times) - t))) if np.isfinite(times).any() else 0
            T = mats[k] @ T
            frame = parent
        return T


def _vector(msg) -> tuple[list, list | None]:
    """(values, names) of a gripper message: JointState, std_msgs/Float64(MultiArray), or JSON."""
    if isinstance(msg, dict):
        for key in ("position", "values", "value", "data", "width"):
            if key in msg:
                return msg[key], msg.get("name")
        raise ValueError(f"a JSON gripper message needs one of position, values, value, data or width; got {sorted(msg)}")
    if hasattr(msg, "position"):
        return list(msg.position), list(msg.name)
    if hasattr(msg, "data"):
        return msg.data, None
    raise ValueError(f"unsupported gripper message type {type(msg).__name__}")


def _get(obj, name):
    return obj[name] if isinstance(obj, dict) else getattr(obj, name)


def decode_image(msg, where: str) -> np.ndarray:
    """``sensor_msgs/Image`` -> (H, W, 3) uint8 RGB, (H, W) float32 (32FC1) or (H, W) uint16 (16UC1)."""
    h, w, enc = int(msg.height), int(msg.width), str(msg.encoding)
    data = bytes(msg.data) if not isinstance(msg.data, (bytes, bytearray)) else msg.data
    layouts = {"rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4),
               "mono8": (np.uint8, 1), "32FC1": (np.float32, 1), "16UC1": (np.uint16, 1), "mono16": (np.uint16, 1)}
    if enc not in layouts:
        raise ValueError(f"{where}: image encoding {enc!r} is not supported ({sorted(layouts)})")
    dtype, ch = layouts[enc]
    row = w * ch * np.dtype(dtype).itemsize
    step = int(msg.step) or row
    if len(data) < step * h:
        raise ValueError(f"{where}: image data has {len(data)} bytes, expected {step * h} ({w}x{h} {enc})")
    a = np.frombuffer(data, np.uint8).reshape(h, step)[:, :row].copy().view(dtype).reshape(h, w, ch)
    if msg.is_bigendian and np.dtype(dtype).itemsize > 1:
        a = a.byteswap()
    if enc.startswith("bgr"):
        a = a[..., [2, 1, 0]]
    if ch == 4:
        a = a[..., :3]
    if enc == "mono8":
        a = np.repeat(a, 3, axis=-1)
    return a[..., 0] if dtype != np.uint8 else np.ascontiguousarray(a)


def nearest(times: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest time for each query, and the absolute time difference (inf without times)."""
    if len(times) == 0:
        return np.zeros(len(query), int), np.full(len(query), np.inf)
    order = np.argsort(times, kind="stable")
    st = times[order]
    right = np.clip(np.searchsorted(st, query), 0, len(st) - 1)
    left = np.clip(right - 1, 0, len(st) - 1)
    pick = np.where(np.abs(query - st[left]) <= np.abs(st[right] - query), left, right)
    return order[pick], np.abs(st[pick] - query)


class McapSource:
    def __init__(self, source, robot):
        self.cfg = source
        self.robot = robot
        patterns = list(source.files)
        files = sorted({Path(p) for pat in patterns for p in glob.glob(str(Path(str(pat)).expanduser()))})
        if not files:
            raise FileNotFoundError(f"mcap source: no files match {patterns}")
        self.files = files
        self.topics = dict(source.get("topics") or {})
        if not self.topics.get("joint_states"):
            raise ValueError("mcap source: topics.joint_states (the reference stream) must be set")
        self.cameras = {name: dict(spec) for name, spec in (source.get("cameras") or {}).items()}
        if not self.cameras:
            raise ValueError("mcap source: no cameras mapped (source.cameras)")
        if self.topics.get("gripper"):
            raise ValueError("mcap source: topics.gripper is gone; map the gripper with source.gripper "
                             "({topic, index, open, closed}, docs/data.md)")
        where = f"mcap source {self.files[0].parent}"
        self.joint_map = joint_map(source, robot, where)
        self.grippers = gripper_sources(source, robot, self.joint_map, where)
        self.tolerance = float(source.get("tolerance_s", 0.02))
        self.time_mode = str(source.get("time", "header"))
        self._first = self.read(0)

    @property
    def location(self) -> str:
        return str(self.files[0].parent)

    @property
    def fps(self) -> float:
        return float(1.0 / np.median(np.diff(self._first.timestamps)))

    def episode_indices(self) -> list[int]:
        return list(range(len(self.files)))

    def camera_specs(self) -> dict[str, dict]:
        return {name: {"height": c.size[0], "width": c.size[1], "depth": c.depth is not None}
                for name, c in self._first.cameras.items()}

    def describe(self) -> dict:
        return {"joint_names": self.robot.joint_names, "action_dim": None, "has_tcp_pose": False, "has_base": True}

    def calibrations(self) -> dict[str, Calibration]:
        """Per camera, the first ``CameraInfo`` of the first file, as a calibration."""
        return dict(self._calibs)

    def read(self, index: int) -> Episode:
        if index == 0 and getattr(self, "_first", None) is not None:
            return self._first
        path = self.files[index]
        streams = {self.topics["joint_states"]}
        streams |= {t for t in [self.topics.get("task"), *(g.topic for g in self.grippers)] if t}
        for name, spec in self.cameras.items():
            streams |= {spec[k] for k in ("image", "depth", "camera_info") if spec.get(k)}
        log = read_log(path, streams, self.time_mode)
        where = f"{path} episode {index}"
        for topic in streams - {self.topics.get("task")}:  # a task channel is optional (source.task)
            if not log.topics.get(topic):
                raise ValueError(f"{where}: no messages on topic {topic} (the log has "
                                 f"{sorted(t for t, m in log.topics.items() if m)})")
        ref = self.topics["joint_states"]
        t_ref = log.times(ref)
        keep = np.ones(len(t_ref), bool)
        picks = {}
        for topic in streams - {ref, self.topics.get("task")}:
            idx, dt = nearest(log.times(topic), t_ref)
            if "camera_info" not in topic:
                keep &= dt <= self.tolerance
            picks[topic] = idx
        frames = np.flatnonzero(keep)
        if len(frames) < 2:
            raise ValueError(f"{where}: fewer than 2 frames have every stream within {self.tolerance} s of {ref}")
        tf = TfBuffer(log)
        world = str(self.cfg.get("world_frame", "world"))
        joint_msgs = [log.topics[ref][i][1] for i in frames]
        joints, gripper = self._joints(joint_msgs, log, picks, frames, where)
        base_frame = self.cfg.get("base_frame")
        t_frames = t_ref[frames]
        base = np.stack([tf.lookup(world, base_frame, t, f"{where} frame {k}") if base_frame else np.eye(4)
                         for k, t in enumerate(t_frames)])
        cameras, calibs = {}, {}
        for name, spec in self.cameras.items():
            img_msgs = [log.topics[spec["image"]][picks[spec["image"]][i]][1] for i in frames]
            rgb = np.stack([decode_image(m, f"{where} frame {k} camera '{name}'") for k, m in enumerate(img_msgs)])
            if rgb.ndim != 4:
                raise ValueError(f"{where} camera '{name}': {spec['image']} is not a colour image")
            depth = None
            if spec.get("depth"):
                depth = np.stack([decode_image(log.topics[spec["depth"]][picks[spec["depth"]][i]][1], f"{where} frame {k} camera '{name}' depth")
                                  for k, i in enumerate(frames)])
                if depth.shape[1:] != rgb.shape[1:3]:
                    raise ValueError(f"{where} camera '{name}': depth is {depth.shape[2]}x{depth.shape[1]} but the image is "
                                     f"{rgb.shape[2]}x{rgb.shape[1]}; depth must be pixel-aligned")
            K = np.full((len(frames), 3, 3), np.nan)
            if spec.get("camera_info"):
                info = log.topics[spec["camera_info"]][0][1]
                calibs[name] = calibration_from_camera_info(info, f"{path} {spec['camera_info']}")
                K[:] = calibs[name].K
            optical = spec.get("frame") or img_msgs[0].header.frame_id
            T = np.stack([tf.lookup(world, optical, t, f"{where} frame {k} camera '{name}'") for k, t in enumerate(t_frames)])
            cameras[name] = CameraFrames(rgb, depth, K, T)
        tasks = self._tasks(log, t_frames)
        if index == 0:
            self._calibs = calibs
        meta = {"file": str(path), "sync": {"reference": ref, "frames_in_log": int(len(t_ref)),
                                            "frames_dropped": int(len(t_ref) - len(frames)), "tolerance_s": self.tolerance}}
        if log.truncated:
            meta["truncated"] = log.truncated
        return Episode(index=index, timestamps=t_frames - t_frames[0], tasks=tasks, gripper=gripper, cameras=cameras,
                       joint_positions=joints, T_ref_base=base, meta=meta)

    def _joints(self, msgs, log, picks, frames, where):
        names = [str(n) for n in _get(msgs[0], "name")]
        idx = joint_indices(names, self.robot, self.joint_map, f"{where} topic {self.topics['joint_states']}")
        pos = np.array([np.asarray(_get(m, "position"), np.float64) for m in msgs])
        cols = []
        for position, g in enumerate(self.grippers):
            if g.topic:
                msgs_g = [log.topics[g.topic][picks[g.topic][i]][1] for i in frames]
                raw = [pick_entry(*_vector(m), g, position, f"{where} topic {g.topic} frame {k}") for k, m in enumerate(msgs_g)]
            else:
                raw = [pick_entry(p, names, g, position, f"{where} topic {self.topics['joint_states']} frame {k}")
                       for k, p in enumerate(pos)]
            cols.append(g.normalise(raw, where))
        return pos[:, idx], np.stack(cols, axis=1)

    def _tasks(self, log, t_frames) -> list[str]:
        topic = self.topics.get("task")
        default = str(self.cfg.get("task", ""))
        if not topic or not log.topics.get(topic):
            return [default] * len(t_frames)
        times = log.times(topic)
        texts = [m["task"] if isinstance(m, dict) else str(m) for _, m in log.topics[topic]]
        k = np.searchsorted(times, t_frames, side="right") - 1
        return [texts[i] if i >= 0 else texts[0] for i in k]


def write_episode_mcap(ep: Episode, path: str | Path, robot, cameras: dict[str, str] | None = None,
                       world_frame: str = "world", base_frame: str = "base_link", camera_offset_s: float = 0.0,
                       chunk_size: int = 1 << 20, joint_names: dict[str, str] | None = None,
                       gripper_topic: str | None = None, depth_encoding: str = "32FC1", compression: str = "zstd") -> Path:
    """Write a raw (world-frame) episode as a ROS 2 MCAP log: joint states (with gripper joints), tf,
    per camera colour, depth and CameraInfo, and the task on a JSON channel.

    ``cameras`` maps camera -> topic prefix (default ``/<camera>``); ``camera_offset_s`` stamps the
    camera messages later than the joint states, as real drivers do. ``joint_names`` renames model
    joints the way a lab's driver would (model -> published name), ``gripper_topic`` publishes the
    gripper joints on a JointState topic of their own (as franka_ros does), and ``depth_encoding``
    is ``32FC1`` (metres) or ``16UC1`` (millimetres). ``compression`` is ``zstd`` or ``none``.
    """
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    from dexbev.data.ros2_msgdefs import MSGDEFS
    from dexbev.geometry.se3 import matrix_to_quat

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cameras = cameras or {c: f"/{c}" for c in ep.cameras}

    def stamp(t):
        sec = int(np.floor(t))
        return {"sec": sec, "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}

    def header(t, frame):
        return {"stamp": stamp(t), "frame_id": frame}

    def tf(parent, child, T, t):
        q = matrix_to_quat(T[:3, :3])
        return {"header": header(t, parent), "child_frame_id": child,
                "transform": {"translation": dict(zip("xyz", T[:3, 3].tolist())), "rotation": dict(zip("xyzw", q.tolist()))}}

    t0 = 1_700_000_000.0  # a plausible wall-clock epoch, so stamps are non-zero
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=CompressionType[compression.upper()])
        s = {k.split("/")[-1]: w.register_msgdef(k, v) for k, v in MSGDEFS.items()}
        # mcap-ros2's Writer wraps an mcap Writer; JSON channels go through that inner writer.
        json_schema = w._writer.register_schema("dexbev/Task", "jsonschema", b'{"type": "object"}')
        task_channel = w._writer.register_channel("/task", "json", json_schema)
        rename = joint_names or {}
        arm_names = [rename.get(j, j) for j in robot.joint_names]
        grip_names = [rename.get(arm.gripper.joint, arm.gripper.joint) for arm in robot.arms.values()]
        for k in range(ep.n_frames):
            t = t0 + float(ep.timestamps[k])
            ns = int(round(t * 1e9))
            grip = [float(arm.gripper.joint_value(ep.gripper[k, a])) for a, arm in enumerate(robot.arms.values())]
            arm_q = list(map(float, ep.joint_positions[k]))
            if gripper_topic:
                w.write_message(gripper_topic, s["JointState"], {"header": header(t, base_frame), "name": grip_names,
                                "position": grip, "velocity": [], "effort": []}, log_time=ns)
                names, q = arm_names, arm_q
            else:
                names, q = arm_names + grip_names, arm_q + grip
            w.write_message("/joint_states", s["JointState"], {"header": header(t, base_frame), "name": names,
                            "position": q, "velocity": [], "effort": []}, log_time=ns)
            transforms = [tf(world_frame, base_frame, ep.T_ref_base[k], t)]
            tc = t + camera_offset_s
            for cam, prefix in cameras.items():
                transforms.append(tf(world_frame, f"{cam}_optical", ep.cameras[cam].T_ref_cam[k], tc))
            w.write_message("/tf", s["TFMessage"], {"transforms": transforms}, log_time=ns)
            w._writer.add_message(task_channel, log_time=ns, data=json.dumps({"task": ep.tasks[k]}).encode(), publish_time=ns)
            for cam, prefix in cameras.items():
                c = ep.cameras[cam]
                h, wd = c.size
                nsc = int(round(tc * 1e9))
                w.write_message(f"{prefix}/color", s["Image"], {"header": header(tc, f"{cam}_optical"), "height": h, "width": wd,
                                "encoding": "rgb8", "is_bigendian": 0, "step": wd * 3, "data": c.rgb[k].tobytes()}, log_time=nsc)
                if c.depth is not None:
                    if depth_encoding == "16UC1":
                        d = np.nan_to_num(c.depth[k] * 1000.0, nan=0.0, posinf=0.0)
                        data, step = np.clip(np.rint(d), 0, 65535).astype(np.uint16).tobytes(), wd * 2
                    else:
                        data, step = np.ascontiguousarray(c.depth[k], np.float32).tobytes(), wd * 4
                    w.write_message(f"{prefix}/depth", s["Image"], {"header": header(tc, f"{cam}_optical"), "height": h, "width": wd,
                                    "encoding": depth_encoding, "is_bigendian": 0, "step": step, "data": data}, log_time=nsc)
                K = c.K[k]
                w.write_message(f"{prefix}/camera_info", s["CameraInfo"], {
                    "header": header(tc, f"{cam}_optical"), "height": h, "width": wd, "distortion_model": "plumb_bob",
                    "d": [0.0] * 5, "k": K.reshape(-1).tolist(), "r": np.eye(3).reshape(-1).tolist(),
                    "p": np.hstack([K, np.zeros((3, 1))]).reshape(-1).tolist(), "binning_x": 0, "binning_y": 0,
                    "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}, log_time=nsc)
        w.finish()
    return path
