"""Reading ROS 2 MCAP logs: messages per topic with their stamps (a truncated file yields its readable
prefix), a tf buffer, image decoding and nearest-time matching. ``dexbev.data.sources.mcap`` builds
episodes from these."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import NonSeekingReader
from mcap_ros2.decoder import DecoderFactory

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
                out.truncated = {
                    "bytes_read": good,
                    "file_size": size,
                    "messages": count,
                    "corrupt": corrupt,
                    "error": f"{type(err).__name__}: {err}",
                }
                break
            good = f.tell()  # the reader has consumed whole records (chunks) up to here
            if channel.message_encoding == "json":
                msg = json.loads(message.data)
            else:
                decode = decoders.decoder_for(channel.message_encoding, schema)
                if decode is None:
                    raise ValueError(
                        f"{path}: topic {channel.topic} has encoding {channel.message_encoding!r}, "
                        "which is neither ROS 2 CDR nor JSON"
                    )
                msg = decode(message.data)
            out.topics[channel.topic].append((_stamp(msg, message.log_time, time_mode), msg))
            count += 1
    if count == 0:
        raise ValueError(
            f"{path}: no readable messages on {sorted(wanted)}"
            + (f" (the file is truncated or corrupt: {out.truncated['error']})" if out.truncated else "")
        )
    if out.truncated:
        t = out.truncated
        last = max((m[-1][0] for m in out.topics.values() if m), default=float("nan"))
        first = min((m[0][0] for m in out.topics.values() if m), default=float("nan"))
        t["seconds_read"] = last - first
        what = "a corrupt chunk (CRC mismatch) and everything after it" if t["corrupt"] else "an incomplete record"
        warnings.warn(
            f"{path}: {'corrupt' if t['corrupt'] else 'truncated'} log; kept {t['messages']} messages "
            f"({t['seconds_read']:.2f} s) from the first {t['bytes_read']} bytes; the last "
            f"{t['file_size'] - t['bytes_read']} of {t['file_size']} bytes "
            f"({100.0 * (1 - t['bytes_read'] / t['file_size']):.0f}%) were {what} and are lost "
            f"({t['error'] or 'end of file'})",
            TruncatedLogWarning,
            stacklevel=2,
        )
    return out


class TfBuffer:
    """``/tf`` and ``/tf_static`` as a tree; ``lookup(target, source, t)`` -> ``T_target_source``."""

    def __init__(self, log: LogMessages):
        self.edges: dict[str, tuple[str, list[float], list[np.ndarray]]] = {}
        for topic in ("/tf_static", "/tf"):
            for t, msg in log.topics.get(topic, []):
                for tr in msg_field(msg, "transforms"):
                    parent, child = msg_field(msg_field(tr, "header"), "frame_id"), msg_field(tr, "child_frame_id")
                    q = msg_field(msg_field(tr, "transform"), "rotation")
                    p = msg_field(msg_field(tr, "transform"), "translation")
                    T = make_transform(
                        quat_to_matrix(
                            [msg_field(q, "x"), msg_field(q, "y"), msg_field(q, "z"), msg_field(q, "w")],
                            f"{log.path} tf {parent}->{child} quaternion",
                        ),
                        [msg_field(p, "x"), msg_field(p, "y"), msg_field(p, "z")],
                    )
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


def joint_vector(msg) -> tuple[list, list | None]:
    """(values, names) of a gripper message: JointState, std_msgs/Float64(MultiArray), or JSON."""
    if isinstance(msg, dict):
        for key in ("position", "values", "value", "data", "width"):
            if key in msg:
                return msg[key], msg.get("name")
        raise ValueError(
            f"a JSON gripper message needs one of position, values, value, data or width; got {sorted(msg)}"
        )
    if hasattr(msg, "position"):
        return list(msg.position), list(msg.name)
    if hasattr(msg, "data"):
        return msg.data, None
    raise ValueError(f"unsupported gripper message type {type(msg).__name__}")


def msg_field(obj, name):
    return obj[name] if isinstance(obj, dict) else getattr(obj, name)


def decode_image(msg, where: str) -> np.ndarray:
    """``sensor_msgs/Image`` -> (H, W, 3) uint8 RGB, (H, W) float32 (32FC1) or (H, W) uint16 (16UC1)."""
    h, w, enc = int(msg.height), int(msg.width), str(msg.encoding)
    data = bytes(msg.data) if not isinstance(msg.data, (bytes, bytearray)) else msg.data
    layouts = {
        "rgb8": (np.uint8, 3),
        "bgr8": (np.uint8, 3),
        "rgba8": (np.uint8, 4),
        "bgra8": (np.uint8, 4),
        "mono8": (np.uint8, 1),
        "32FC1": (np.float32, 1),
        "16UC1": (np.uint16, 1),
        "mono16": (np.uint16, 1),
    }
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


@dataclass
class JointPublisher:
    """The messages of one publisher on a joint-state topic: its joint names, their (sorted) stamps and values."""

    names: tuple[str, ...]
    times: np.ndarray  # (N,) seconds
    positions: np.ndarray  # (N, len(names))

    @property
    def period(self) -> float:
        return float(np.median(np.diff(self.times))) if len(self.times) > 1 else 0.0


def joint_publishers(messages: list, clock_joints: list[str], where: str) -> list[JointPublisher]:
    """A joint-state topic's messages split by publisher: several drivers (an arm at 10 Hz, a gripper at 30 Hz) often
    share ``/joint_states``, each message naming only its own joints, and ``robot_state_publisher`` merges them by
    name. Publishers are told apart by their name lists; the first returned is the frame clock, the one publishing
    most of ``clock_joints`` (the robot's arm joints, by their source names), ties going to the first heard."""
    groups: dict[tuple[str, ...], list] = {}
    for t, msg in messages:
        names = tuple(str(n) for n in msg_field(msg, "name"))
        position = np.asarray(msg_field(msg, "position"), np.float64)
        if len(position) != len(names):
            raise ValueError(
                f"{where}: the message at t={float(t):.6f} s names {len(names)} joints but has {len(position)} "
                "positions"
            )
        groups.setdefault(names, []).append((float(t), position))
    publishers = []
    for names, samples in groups.items():
        order = np.argsort([t for t, _ in samples], kind="stable")
        times = np.array([samples[i][0] for i in order])
        positions = np.array([samples[i][1] for i in order]).reshape(len(order), len(names))
        publishers.append(JointPublisher(names, times, positions))
    wanted = set(clock_joints)
    clock = max(range(len(publishers)), key=lambda i: (len(wanted & set(publishers[i].names)), -i))
    return [publishers[clock], *(p for i, p in enumerate(publishers) if i != clock)]


def merged_joints(publishers: list[JointPublisher], frames: np.ndarray, t_frames: np.ndarray):
    """(names, (F, n) positions) at the frame clock: the clock publisher's joints at its own ``frames``, every other
    publisher's joints linearly interpolated to ``t_frames`` from that publisher's samples. A joint two publishers
    name is taken from the first (the clock, then in the order heard)."""
    names, columns = [], []
    for k, pub in enumerate(publishers):
        for j, name in enumerate(pub.names):
            if name in names:
                continue
            names.append(name)
            values = pub.positions[frames, j] if k == 0 else np.interp(t_frames, pub.times, pub.positions[:, j])
            columns.append(values)
    return names, np.stack(columns, axis=1) if columns else np.zeros((len(t_frames), 0))
