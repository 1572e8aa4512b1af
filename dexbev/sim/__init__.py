"""Simulation: MuJoCo scenes, cameras in the OpenCV convention, and (later) the sim benchmark."""

import os

# Headless rendering: EGL (Mesa's software driver without a GPU) unless the user chose otherwise.
# This must be set before mujoco is imported anywhere.
os.environ.setdefault("MUJOCO_GL", "egl")

from dexbev.sim.cameras import RgbdFrame, RgbdRenderer, camera_from_mujoco, camera_intrinsics  # noqa: E402

__all__ = ["RgbdFrame", "RgbdRenderer", "camera_from_mujoco", "camera_intrinsics"]
