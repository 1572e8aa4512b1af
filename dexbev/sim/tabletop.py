"""Procedural MuJoCo table-top scenes with known geometry, for the demo and as test ground truth.

The world frame has z up and the floor at z = 0. A scene optionally has a table; the BEV frame of a
table-top scene sits at the centre of the table surface (``roi_bottom_center``), so
``T_world_bev`` is a pure translation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dexbev.geometry.camera import look_at
from dexbev.geometry.se3 import make_transform
from dexbev.sim.cameras import mjcf_camera_attributes


@dataclass(frozen=True)
class Shape:
    """A static primitive: ``kind`` box (half sizes), cylinder (radius, half height) or sphere (radius)."""

    name: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    yaw_deg: float = 0.0

    @property
    def top(self) -> float:
        """World z of the shape's highest point."""
        half_height = {"box": lambda s: s[2], "cylinder": lambda s: s[1], "sphere": lambda s: s[0]}[self.kind]
        return self.pos[2] + half_height(self.size)


@dataclass(frozen=True)
class Camera:
    name: str
    T_world_cam: np.ndarray  # OpenCV axes
    fovy_deg: float = 58.0


@dataclass(frozen=True)
class TabletopScene:
    shapes: tuple[Shape, ...]
    cameras: tuple[Camera, ...] = ()
    T_world_bev: np.ndarray = field(default_factory=lambda: np.eye(4))
    max_width: int = 640
    max_height: int = 480

    def to_xml(self) -> str:
        geoms = "\n".join(_geom_xml(s) for s in self.shapes)
        cams = "\n".join(
            '    <camera name="{}" pos="{pos}" xyaxes="{xyaxes}" fovy="{:.6g}"/>'.format(
                c.name, c.fovy_deg, **mjcf_camera_attributes(c.T_world_cam)
            )
            for c in self.cameras
        )
        return f"""<mujoco model="dexbev_tabletop">
  <visual>
    <global offwidth="{self.max_width}" offheight="{self.max_height}"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.34 0.38" rgb2="0.26 0.28 0.31"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 3" dir="0.2 0.3 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <geom name="floor" type="plane" size="5 5 0.1" material="floor"/>
{geoms}
{cams}
  </worldbody>
</mujoco>
"""

    def shape(self, name: str) -> Shape:
        for s in self.shapes:
            if s.name == name:
                return s
        raise KeyError(name)


def _geom_xml(s: Shape) -> str:
    size = " ".join(f"{v:.6g}" for v in s.size)
    pos = " ".join(f"{v:.6g}" for v in s.pos)
    rgba = " ".join(f"{v:.4g}" for v in s.rgba)
    return (
        f'    <geom name="{s.name}" type="{s.kind}" size="{size}" pos="{pos}" euler="0 0 {s.yaw_deg:.6g}" '
        f'rgba="{rgba}"/>'
    )


def orbit_camera(name: str, target, azimuth_deg: float, elevation_deg: float, distance: float, fovy_deg=58.0) -> Camera:
    """A camera on a sphere around ``target`` (azimuth from +x towards +y, elevation above the horizon)."""
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    target = np.asarray(target, dtype=np.float64)
    eye = target + distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return Camera(name, look_at(eye, target), fovy_deg)


TABLE_HEIGHT = 0.75


def demo_tabletop(
    cameras: dict[str, tuple[float, float, float]], fovy_deg: float = 58.0, width=640, height=480
) -> TabletopScene:
    """A table with six objects; ``cameras`` maps names to (azimuth deg, elevation deg, distance m)."""
    h = TABLE_HEIGHT
    shapes = (
        Shape("table", "box", (0.6, 0.45, 0.025), (0.0, 0.0, h - 0.025), (0.62, 0.48, 0.33, 1)),
        Shape("red_cube", "box", (0.03, 0.03, 0.03), (0.18, 0.12, h + 0.03), (0.85, 0.15, 0.12, 1), 20),
        Shape("green_block", "box", (0.12, 0.025, 0.03), (-0.2, 0.18, h + 0.03), (0.2, 0.7, 0.25, 1), -35),
        Shape("blue_tower", "box", (0.04, 0.04, 0.11), (-0.15, -0.2, h + 0.11), (0.15, 0.3, 0.85, 1), 10),
        Shape("yellow_ball", "sphere", (0.045,), (0.3, -0.15, h + 0.045), (0.95, 0.8, 0.1, 1)),
        Shape("white_mug", "cylinder", (0.04, 0.055), (0.02, -0.05, h + 0.055), (0.92, 0.92, 0.9, 1)),
        Shape("plate", "cylinder", (0.1, 0.008), (0.35, 0.25, h + 0.008), (0.7, 0.7, 0.75, 1)),
    )
    target = (0.0, 0.0, h)
    cams = tuple(orbit_camera(n, target, *spec, fovy_deg=fovy_deg) for n, spec in cameras.items())
    return TabletopScene(shapes, cams, make_transform(t=target), width, height)
