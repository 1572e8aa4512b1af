"""Simulation: MuJoCo scenes, cameras in the OpenCV convention, and (later) the sim benchmark."""

from dexbev.sim.cameras import RgbdFrame, RgbdRenderer, camera_from_mujoco, camera_intrinsics

__all__ = ["RgbdFrame", "RgbdRenderer", "camera_from_mujoco", "camera_intrinsics"]
