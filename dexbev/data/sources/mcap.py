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
in the episode's ``meta.sync``). Several publishers on the joint-state topic (an arm driver and a gripper driver,
each naming only its joints) are merged by name: the arm's publisher is the clock, the others' joints are
interpolated to it (``mcap_log.joint_publishers``). Camera poses come from ``/tf`` and ``/tf_static`` (the image
header's ``frame_id``, or ``frame``, is the OpenCV optical frame). Intrinsics and distortion come
from ``CameraInfo`` (a calibration file in the dataset config overrides them).

A truncated file (a crashed recorder) yields its readable prefix with a warning that says how much
was lost; it is read with the non-seeking reader without time ordering (an indexed reader needs the
summary a crashed recorder never wrote). A file with
nothing readable is an error.
"""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np

from dexbev.data.calibration import Calibration, calibration_from_camera_info
from dexbev.data.episode import CameraFrames, Episode
from dexbev.data.sources.mapping import check_camera_mapping, gripper_sources, joint_indices, joint_map, pick_entry
from dexbev.data.sources.mcap_log import (
    LogMessages,
    TfBuffer,
    decode_image,
    joint_publishers,
    joint_vector,
    merged_joints,
    nearest,
    read_log,
)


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
        check_camera_mapping(self.cameras, f"mcap source {self.files[0].parent}")
        if self.topics.get("gripper"):
            raise ValueError(
                "mcap source: topics.gripper is gone; map the gripper with source.gripper "
                "({topic, index, open, closed}, docs/data.md)"
            )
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
        return {
            name: {"height": c.size[0], "width": c.size[1], "depth": c.depth is not None}
            for name, c in self._first.cameras.items()
        }

    def describe(self) -> dict:
        return {"joint_names": self.robot.joint_names, "action_dim": None, "has_tcp_pose": False, "has_base": True}

    def calibrations(self) -> dict[str, Calibration]:
        """Per camera, the first ``CameraInfo`` of the first file, as a calibration."""
        return dict(self._calibs)

    def read(self, index: int) -> Episode:
        if index == 0 and getattr(self, "_first", None) is not None:
            return self._first
        path = self.files[index]
        streams = self._streams()
        log = read_log(path, streams, self.time_mode)
        where = f"{path} episode {index}"
        ref, publishers, picks, frames = self._synchronise(log, streams, where)
        t_frames = publishers[0].times[frames]
        tf = TfBuffer(log)
        world = str(self.cfg.get("world_frame", "world"))
        joints, gripper = self._joints(publishers, frames, t_frames, log, picks, where)
        base_frame = self.cfg.get("base_frame")
        base = np.stack(
            [
                tf.lookup(world, base_frame, t, f"{where} frame {k}") if base_frame else np.eye(4)
                for k, t in enumerate(t_frames)
            ]
        )
        cameras, calibs = {}, {}
        for name, spec in self.cameras.items():
            cameras[name], calib = self._camera(log, name, spec, picks, frames, tf, world, t_frames, path, where)
            if calib is not None:
                calibs[name] = calib
        if index == 0:
            self._calibs = calibs
        clock = publishers[0].times
        sync = {
            "reference": ref,
            "frames_in_log": int(len(clock)),
            "frames_dropped": int(len(clock) - len(frames)),
            "tolerance_s": self.tolerance,
            **({"joint_publishers": [list(p.names) for p in publishers]} if len(publishers) > 1 else {}),
        }
        meta = {"file": str(path), "sync": sync, **({"truncated": log.truncated} if log.truncated else {})}
        return Episode(
            index=index,
            timestamps=t_frames - t_frames[0],
            tasks=self._tasks(log, t_frames),
            gripper=gripper,
            cameras=cameras,
            joint_positions=joints,
            T_ref_base=base,
            meta=meta,
        )

    def _streams(self) -> set[str]:
        """Every topic an episode reads: the reference stream, the task and gripper topics, the cameras'."""
        streams = {self.topics["joint_states"]}
        streams |= {t for t in [self.topics.get("task"), *(g.topic for g in self.grippers)] if t}
        for spec in self.cameras.values():
            streams |= {spec[k] for k in ("image", "depth", "camera_info") if spec.get(k)}
        return streams

    def _synchronise(self, log: LogMessages, streams: set[str], where: str):
        """The reference stream's publishers (the frame clock first: ``joint_publishers``), each other stream's
        nearest message per frame, and the frames where every stream (but CameraInfo) lies within ``tolerance_s``
        and every other joint publisher has a sample within ``tolerance_s`` or one of its own periods."""
        for topic in streams - {self.topics.get("task")}:  # a task channel is optional (source.task)
            if not log.topics.get(topic):
                raise ValueError(
                    f"{where}: no messages on topic {topic} (the log has "
                    f"{sorted(t for t, m in log.topics.items() if m)})"
                )
        ref = self.topics["joint_states"]
        arm_joints = [self.joint_map[j] for j in self.robot.joint_names]
        publishers = joint_publishers(log.topics[ref], arm_joints, f"{where} topic {ref}")
        t_ref = publishers[0].times
        keep = np.ones(len(t_ref), bool)
        for other in publishers[1:]:  # interpolated to the clock, so a sample within a period of its own will do
            keep &= nearest(other.times, t_ref)[1] <= max(self.tolerance, other.period)
        picks = {}
        for topic in streams - {ref, self.topics.get("task")}:
            idx, dt = nearest(log.times(topic), t_ref)
            if "camera_info" not in topic:
                keep &= dt <= self.tolerance
            picks[topic] = idx
        frames = np.flatnonzero(keep)
        if len(frames) < 2:
            raise ValueError(f"{where}: fewer than 2 frames have every stream within {self.tolerance} s of {ref}")
        return ref, publishers, picks, frames

    def _camera(
        self, log, name, spec, picks, frames, tf, world, t_frames, path, where
    ) -> tuple[CameraFrames, Calibration | None]:
        """One camera's frames (colour, pixel-aligned depth, ``K`` from CameraInfo, pose from tf) and its
        calibration."""
        img_msgs = [log.topics[spec["image"]][picks[spec["image"]][i]][1] for i in frames]
        rgb = np.stack([decode_image(m, f"{where} frame {k} camera '{name}'") for k, m in enumerate(img_msgs)])
        if rgb.ndim != 4:
            raise ValueError(f"{where} camera '{name}': {spec['image']} is not a colour image")
        depth = None
        if spec.get("depth"):
            msgs = [log.topics[spec["depth"]][picks[spec["depth"]][i]][1] for i in frames]
            depth = np.stack([decode_image(m, f"{where} frame {k} camera '{name}' depth") for k, m in enumerate(msgs)])
            if depth.shape[1:] != rgb.shape[1:3]:
                raise ValueError(
                    f"{where} camera '{name}': depth is {depth.shape[2]}x{depth.shape[1]} but the image is "
                    f"{rgb.shape[2]}x{rgb.shape[1]}; depth must be pixel-aligned"
                )
        K, calib = np.full((len(frames), 3, 3), np.nan), None
        if spec.get("camera_info"):
            info = log.topics[spec["camera_info"]][0][1]
            calib = calibration_from_camera_info(info, f"{path} {spec['camera_info']}")
            K[:] = calib.K
        optical = spec.get("frame") or img_msgs[0].header.frame_id
        T = np.stack(
            [tf.lookup(world, optical, t, f"{where} frame {k} camera '{name}'") for k, t in enumerate(t_frames)]
        )
        return CameraFrames(rgb, depth, K, T), calib

    def _joints(self, publishers, frames, t_frames, log, picks, where):
        """Arm joints and grippers per frame, merged by name over the joint-state topic's publishers."""
        names, pos = merged_joints(publishers, frames, t_frames)
        idx = joint_indices(names, self.robot, self.joint_map, f"{where} topic {self.topics['joint_states']}")
        cols = []
        for position, g in enumerate(self.grippers):
            if g.topic:
                msgs_g = [log.topics[g.topic][picks[g.topic][i]][1] for i in frames]
                raw = [
                    pick_entry(*joint_vector(m), g, position, f"{where} topic {g.topic} frame {k}")
                    for k, m in enumerate(msgs_g)
                ]
            else:
                raw = [
                    pick_entry(p, names, g, position, f"{where} topic {self.topics['joint_states']} frame {k}")
                    for k, p in enumerate(pos)
                ]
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
