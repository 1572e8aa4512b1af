"""Scenes with known geometry, rendered by MuJoCo: the ground truth of the geometry tests."""

from __future__ import annotations

import mujoco
import numpy as np

from dexbev.geometry import CameraView, compose, invert_transform
from dexbev.sim.cameras import RgbdRenderer
from dexbev.sim.tabletop import Camera, Shape, TabletopScene, orbit_camera

#: Boxes standing on the floor (z = 0): name -> (half sizes, centre x, y, yaw deg).
BOXES = {
    "box_a": ((0.05, 0.05, 0.05), (0.20, 0.10), 0.0),
    "box_b": ((0.12, 0.04, 0.08), (-0.25, 0.20), 30.0),
    "box_c": ((0.06, 0.09, 0.15), (0.05, -0.30), -15.0),
}


def box_scene(cameras: list[Camera], width: int, height: int) -> TabletopScene:
    shapes = tuple(
        Shape(name, "box", half, (x, y, half[2]), (0.2 + 0.3 * i, 0.5, 0.8 - 0.3 * i, 1), yaw)
        for i, (name, (half, (x, y), yaw)) in enumerate(BOXES.items())
    )
    return TabletopScene(shapes, tuple(cameras), np.eye(4), width, height)


def random_orbit_cameras(rng, n: int, fovy_deg: float = 60.0) -> list[Camera]:
    cams = []
    for i in range(n):
        target = (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0)
        cams.append(
            orbit_camera(f"cam{i}", target, rng.uniform(-180, 180), rng.uniform(30, 80), rng.uniform(0.9, 1.8), fovy_deg)
        )
    return cams


def render_scene(scene: TabletopScene, width: int, height: int, segmentation: bool = False):
    model = mujoco.MjModel.from_xml_string(scene.to_xml())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with RgbdRenderer(model, width, height) as renderer:
        frames = [renderer.render(data, cam.name, segmentation=segmentation) for cam in scene.cameras]
    return model, frames


def views_in_bev(scene: TabletopScene, frames) -> list[CameraView]:
    T_bev_world = invert_transform(scene.T_world_bev)
    return [CameraView(f.rgb, f.depth, f.K, compose(T_bev_world, f.T_world_cam), f.name) for f in frames]
