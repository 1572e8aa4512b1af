"""Check the renderer's lighter meshes against the full ones, on frames of real expert episodes.

``compare_render_meshes(task, robot)`` runs the scripted expert (camera and layout mutated, so the robot is seen
from many sides) and, every ``every`` steps, renders each camera twice from the same state: with the full
meshes and with ``meshes``. It returns one ``RenderAgreement`` per camera image, and the render time of each.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from dexbev.sim.render_mesh import RENDER_MESHES, RenderAgreement, RenderMeshes, render_agreement, scene_faces


@dataclass
class RenderComparison:
    task: str
    robot: str
    faces_full: int
    faces_light: int
    agreements: list[RenderAgreement]
    ms_full: list[float]  # per frame, all cameras
    ms_light: list[float]

    def worst(self) -> tuple[float, float]:
        """(the lowest share of robot pixels within tolerance, the lowest robot IoU) over the images that see
        the robot."""
        seen = [a for a in self.agreements if a.robot_pixels >= 20] or self.agreements
        return min(a.depth_within for a in seen), min(a.robot_iou for a in seen)


def compare_render_meshes(
    task: str,
    robot: str,
    seeds=(7000, 7001, 7002),
    every: int = 15,
    condition: str = "camera+layout",
    meshes: RenderMeshes = RENDER_MESHES,
) -> RenderComparison:
    from dexbev.sim.benchmark import BenchmarkEnv
    from dexbev.sim.cameras import RgbdRenderer
    from dexbev.sim.experts import ScriptedExpert
    from dexbev.sim.render_mesh import render_model

    with BenchmarkEnv(task, robot, render_meshes=None) as env:
        full = env._renderer
        h, w = env.image_size
        light = RgbdRenderer(env.model, w, h, meshes)
        robot_geoms = env.robot_geoms()
        expert = ScriptedExpert(task, env.arm_order)
        out = RenderComparison(
            task, robot, scene_faces(env.model), scene_faces(render_model(env.model, meshes)), [], [], []
        )
        try:
            for seed in seeds:
                obs = env.reset(seed, condition, render=False)
                expert.reset(seed)
                success = False
                while env.steps < env.spec.horizon and not success:
                    if env.steps % every == 0:
                        for renderer, times in ((full, out.ms_full), (light, out.ms_light)):
                            start = time.perf_counter()
                            for cam in env.cameras:
                                renderer.render(env.data, cam)
                            times.append(1e3 * (time.perf_counter() - start))
                        for cam in env.cameras:
                            a, b = (r.render(env.data, cam, segmentation=True) for r in (full, light))
                            out.agreements.append(render_agreement(a, b, robot_geoms))
                    obs, success = env.step(expert.act(obs)[0], render=False)
        finally:
            light.close()
    return out
