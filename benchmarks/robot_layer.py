"""The robot layer's cost on one core (median of repeats; ratio vs a plain reference in the same process).

    make bench BENCH=robot_layer      # or: .venv/bin/python benchmarks/robot_layer.py [--repeats N] [--robot ur5e]

One Lift observation (128² agentview + wrist camera, the result datasets' BEV: 0.6 m at 128², fill 1), mid-reach:
* ``Robot.surface``: forward kinematics and the surface mesh in the base frame;
* the robot's depth in each camera (``mesh_depth``), against MuJoCo rendering that camera's segmentation (the
  reference the tests check the mask against);
* the robot layer (``mesh_bev``);
* the whole scene BEV (``scene_bev``: masks, masked BEV and layer), against the plain BEV without the robot layer,
  which is what the cache and evaluation paid before.
"""

from __future__ import annotations

import argparse

import _common  # first: it sets the thread counts before numpy and torch load
import numpy as np

from dexbev.align.frames import roi_frame
from dexbev.data.robot_layer import scene_bev
from dexbev.geometry import BevGrid, CameraView, bev_from_views, invert_transform
from dexbev.geometry.mesh import mesh_bev, mesh_depth
from dexbev.sim.benchmark import BenchmarkEnv

_common.pin_one_core()
ROI = {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]}


def median_ms(fn, repeats: int) -> float:
    return 1e3 * _common.median_seconds(fn, repeats, warmup=2)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--robot", default="panda")
    args = parser.parse_args(argv)
    R = args.repeats
    grid = BevGrid(0.6, 128, -0.05, 1.0, 1)
    T_bev_world = invert_transform(roi_frame(ROI))
    with BenchmarkEnv("lift", args.robot) as env:
        obs = env.reset(5000, "camera+layout")
        for _ in range(25):
            action = np.zeros(env.env.action_dim)
            action[2] = -0.5
            obs, _ = env.step(action)
        robot = env.robot
        T_bev_base = T_bev_world @ obs["T_world_base"]
        views = [
            CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
            for c in obs["images"]
        ]
        vertices, faces = robot.surface(obs["joint_positions"], obs["gripper"])
        rows = [
            (
                "Robot.surface (FK + mesh in the base frame)",
                median_ms(lambda: robot.surface(obs["joint_positions"], obs["gripper"]), R),
                None,
                "",
            )
        ]
        for cam, view in zip(obs["images"], views):
            T_cam_base = invert_transform(view.T_bev_cam) @ T_bev_base
            ours = median_ms(lambda v=view, T=T_cam_base: mesh_depth(vertices, faces, v.K, T, v.shape), R)
            mujoco = median_ms(lambda c=cam: env._renderer.render(env.data, c, segmentation=True), R)
            rows.append((f"robot depth in {cam} 128² (mesh_depth)", ours, mujoco, "MuJoCo render + segmentation"))
        surface_bev = vertices @ T_bev_base[:3, :3].T + T_bev_base[:3, 3]
        rows.append(("robot layer 128² (mesh_bev)", median_ms(lambda: mesh_bev(surface_bev, faces, grid), R), None, ""))

        def full():
            return scene_bev(views, grid, robot.surface(obs["joint_positions"], obs["gripper"]), T_bev_base)

        plain = median_ms(lambda: bev_from_views(views, grid), R)
        rows.append(
            ("scene BEV: surface, 2 masks, BEV, layer", median_ms(full, R), plain, "plain BEV (no robot layer)")
        )
    print(
        f"{args.robot}, {len(faces)} surface triangles; one core, median of {R} repeats; ratio = reference / measured\n"
    )
    _common.print_table(
        ["measurement", "ms", "reference ms", "ratio", "reference"],
        [
            (name, f"{ms:.2f}", "" if ref is None else f"{ref:.2f}", "" if ref is None else f"{ref / ms:.2f}", what)
            for name, ms, ref, what in rows
        ],
        numeric=[False, True, True, True, False],
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
