"""A benchmark observation in the BEV frame of a robot's dataset, as every family reads it: the frame itself and
the 20-D proprioception (``dexbev.layout``) the aligned stores and the caches hold."""

from __future__ import annotations

import numpy as np

from dexbev.align.frames import heading_frame, roi_frame
from dexbev.align.table import table_frame, table_points
from dexbev.geometry import matrix_to_quat
from dexbev.layout import pack_state


def bev_frame(bev: dict):
    """``obs -> T_world_bev`` for a dataset's BEV settings (``frame``, ``roi``, and ``table_camera`` for a frame
    that follows the table)."""
    if bev["frame"] == "robot_base":
        return lambda obs: heading_frame(obs["T_world_base"])
    if bev["frame"] == "table":
        return ObservedTableFrame(bev["roi"], bev["table_camera"])
    if not isinstance(bev.get("roi"), dict):
        raise ValueError(f"BEV frame roi_bottom_center needs an RoI {{center, size}}, got {bev.get('roi')!r}")
    T = roi_frame(bev["roi"])
    return lambda obs: T


class ObservedTableFrame:
    """``bev.frame: table`` in closed loop: the RoI frame moved onto the table plane that the camera sees in each
    observation with its depth (as the aligned stage places each demo's frame), and the last such frame for the
    steps between renders."""

    def __init__(self, roi: dict, camera: str):
        self.roi, self.camera, self.T_ref, self.last = roi, camera, roi_frame(roi), None

    def __call__(self, obs: dict) -> np.ndarray:
        depth = (obs.get("depth") or {}).get(self.camera)
        if depth is not None:
            points = table_points(depth, obs["K"][self.camera], obs["T_world_cam"][self.camera], self.roi)
            self.last = table_frame(points, self.T_ref)
        if self.last is None:
            raise ValueError(f"bev.frame table: the first observation needs depth[{self.camera!r}]")
        return self.last


def bev_proprio(obs: dict, robot, T_bev_world: np.ndarray) -> np.ndarray:
    """The 20-D proprioception (``dexbev.layout``) of a benchmark observation in the BEV frame, as the aligned
    stores and the cache hold it."""
    T_bev_tcp = np.stack([T_bev_world @ obs["T_world_base"] @ obs["T_base_tcp"][a] for a in robot.arm_names])
    g = np.array([obs["gripper"][a] for a in robot.arm_names])
    return pack_state(T_bev_tcp[:, :3, 3], matrix_to_quat(T_bev_tcp[:, :3, :3]), g)[0]
