"""A benchmark observation in the BEV frame of a robot's dataset, as every family reads it: the frame itself and
the 20-D proprioception (``dexbev.layout``) the aligned stores and the caches hold."""

from __future__ import annotations

import numpy as np

from dexbev.align.frames import heading_frame, roi_frame
from dexbev.align.table import table_frame, table_points
from dexbev.geometry import matrix_to_quat
from dexbev.layout import pack_state

#: The frame of every checkpoint written before checkpoints recorded theirs (``bev_frame``): each was trained on
#: datasets in the RoI's bottom centre, which stays with the world.
LEGACY_FRAME = {"frame": "roi_bottom_center"}


def frame_record(records: list[dict], where: str = "") -> dict:
    """The BEV frame a policy trained on data with these frame records (aligned stores' ``info.bev``, caches'
    ``bev_frame``) is in, as its checkpoint records it: ``frame``, the ``roi`` and, for a frame that follows the
    table, ``table_camera``. Data in two frames cannot train one policy."""
    kinds = sorted({(str(r.get("frame")), str(r.get("table_camera"))) for r in records})
    if len(kinds) > 1:
        raise ValueError(f"{where}the datasets are in different BEV frames {kinds}: one policy reads one frame")
    return {k: records[0][k] for k in ("frame", "roi", "table_camera") if records[0].get(k) is not None}


def trained_bev(state: dict, bev: dict) -> dict:
    """The BEV settings to run checkpoint ``state`` with: the dataset's ``bev`` (its RoI, its raster) in the frame the
    checkpoint was trained in (its ``bev_frame``, else ``LEGACY_FRAME``), so a checkpoint is run in its own frame
    whatever the dataset's config says today."""
    trained = state.get("bev_frame") or LEGACY_FRAME
    if trained["frame"] == bev.get("frame") and trained.get("table_camera") == bev.get("table_camera"):
        return bev
    out = {k: v for k, v in bev.items() if k != "table_camera"}
    out["frame"] = trained["frame"]
    if trained["frame"] == "table":
        out["table_camera"] = trained["table_camera"]
    if not isinstance(out.get("roi"), dict) and isinstance(trained.get("roi"), dict):
        out["roi"] = trained["roi"]
    return out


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


def start_episode(frame_of) -> None:
    """A frame of ``bev_frame`` at an episode's start: one that follows the table forgets the last episode's table."""
    if isinstance(frame_of, ObservedTableFrame):
        frame_of.reset()


def needs_view(frame_of) -> bool:
    """Whether a frame of ``bev_frame`` needs the next observation's camera views: one that follows the table, until
    it has seen this episode's (so a policy that reads no image, the privileged-state one, still gets its frame)."""
    return isinstance(frame_of, ObservedTableFrame) and frame_of.last is None


class ObservedTableFrame:
    """``bev.frame: table`` in closed loop: the RoI frame moved onto the table plane that the camera sees in each
    observation with its depth (as the aligned stage places each demo's frame), and the episode's last such frame
    for the steps between renders and for a view that shows no table top (the arm in front of a low camera).
    ``reset()`` starts an episode: its first observation must show the table."""

    def __init__(self, roi: dict, camera: str):
        self.roi, self.camera, self.T_ref, self.last = roi, camera, roi_frame(roi), None

    def reset(self) -> None:
        self.last = None

    def __call__(self, obs: dict) -> np.ndarray:
        depth = (obs.get("depth") or {}).get(self.camera)
        if depth is not None:
            points = table_points(depth, obs["K"][self.camera], obs["T_world_cam"][self.camera], self.roi)
            try:
                self.last = table_frame(points, self.T_ref)
            except ValueError as err:
                if self.last is None:
                    raise ValueError(f"bev.frame table: the episode's first {self.camera!r} view: {err}") from err
        if self.last is None:
            raise ValueError(f"bev.frame table: the first observation needs depth[{self.camera!r}]")
        return self.last


def bev_proprio(obs: dict, robot, T_bev_world: np.ndarray) -> np.ndarray:
    """The 20-D proprioception (``dexbev.layout``) of a benchmark observation in the BEV frame, as the aligned
    stores and the cache hold it."""
    T_bev_tcp = np.stack([T_bev_world @ obs["T_world_base"] @ obs["T_base_tcp"][a] for a in robot.arm_names])
    g = np.array([obs["gripper"][a] for a in robot.arm_names])
    return pack_state(T_bev_tcp[:, :3, 3], matrix_to_quat(T_bev_tcp[:, :3, :3]), g)[0]
