"""The table-top geometry demo (``make tabletop``): a MuJoCo scene from 3 cameras, lifted to 3D and into one BEV image.

Writes, under ``out_dir``: ``bev_rgb.png``, ``bev_height.png``, ``bev_vertex.png``, each camera's
``<name>_rgb.png`` and ``<name>_vertex.png`` (its aligned vertex map in the BEV frame),
``overview.png``, and ``report.md`` / ``report.json`` (points per view, occupancy, time per stage).

Usage: ``python -m dexbev.tabletop_demo [hydra overrides]``, e.g.
``python -m dexbev.tabletop_demo width=320 height=240``.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from pathlib import Path

import mujoco
import numpy as np
from omegaconf import DictConfig, OmegaConf

from dexbev.config import load_config
from dexbev.geometry import BevGrid, CameraView, bev_from_views, compose, invert_transform
from dexbev.geometry.viz import height_image, overview_sheet, save_png, vertex_image
from dexbev.io import write_json, write_text
from dexbev.sim.cameras import RgbdRenderer
from dexbev.sim.tabletop import demo_tabletop


class _Stopwatch:
    def __init__(self):
        self.seconds: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str):
        print(f"[demo] {name} ...", flush=True)
        start = time.perf_counter()
        yield
        self.seconds[name] = time.perf_counter() - start


def run(cfg: DictConfig) -> dict:
    """Run the demo for a composed ``conf/demo.yaml``; returns the report (also written to disk)."""
    out = Path(cfg.out_dir)
    grid = BevGrid.from_config(cfg.bev)
    watch = _Stopwatch()

    with watch.stage("build scene"):
        cameras = {name: tuple(spec) for name, spec in cfg.cameras.items()}
        scene = demo_tabletop(cameras, fovy_deg=cfg.fovy_deg, width=cfg.width, height=cfg.height)
        model = mujoco.MjModel.from_xml_string(scene.to_xml())
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    with watch.stage("render RGB-D"):
        with RgbdRenderer(model, cfg.width, cfg.height) as renderer:
            frames = [renderer.render(data, cam.name) for cam in scene.cameras]
    T_bev_world = invert_transform(scene.T_world_bev, "T_world_bev")
    views = [CameraView(f.rgb, f.depth, f.K, compose(T_bev_world, f.T_world_cam), f.name) for f in frames]
    with watch.stage("aligned vertex maps"):
        vertex_maps = {v.name: v.vertex_map() for v in views}
    with watch.stage("BEV image"):
        bev_from_views(views, grid)  # first call compiles (or loads) the kernels
        start = time.perf_counter()
        bev = bev_from_views(views, grid)
        bev_ms = (time.perf_counter() - start) * 1e3
    with watch.stage("write PNGs"):
        save_png(out / "bev_rgb.png", bev.rgb)
        save_png(out / "bev_height.png", height_image(bev))
        save_png(out / "bev_vertex.png", vertex_image(bev.vertex, grid))
        for view in views:
            save_png(out / f"{view.name}_rgb.png", view.rgb)
            save_png(out / f"{view.name}_vertex.png", vertex_image(vertex_maps[view.name], grid))
        overview_sheet(
            out / "overview.png",
            [(v.name, v.rgb, vertex_maps[v.name]) for v in views],
            bev,
            title=f"DexBEV demo: {len(views)} cameras -> {grid.resolution}x{grid.resolution} BEV over {grid.extent} m",
        )

    half = grid.extent / 2
    report = {
        "image_size": [cfg.height, cfg.width],
        "bev": OmegaConf.to_container(cfg.bev),
        "views": {
            v.name: {
                "valid_points": int(np.isfinite(vertex_maps[v.name]).all(axis=-1).sum()),
                "points_in_bev": int(_in_bev(vertex_maps[v.name], half, grid).sum()),
            }
            for v in views
        },
        "bev_occupied_cells": int(bev.occupancy.sum()),
        "bev_occupancy": float(bev.occupancy.mean()),
        "bev_from_views_ms": bev_ms,
        "seconds_per_stage": {k: round(v, 4) for k, v in watch.seconds.items()},
    }
    write_json(out / "report.json", report)
    write_text(out / "report.md", _markdown(report, out))
    return report


def _in_bev(vertex: np.ndarray, half: float, grid: BevGrid) -> np.ndarray:
    x, y, z = vertex[..., 0], vertex[..., 1], vertex[..., 2]
    with np.errstate(invalid="ignore"):
        return (np.abs(x) < half) & (np.abs(y) < half) & (z >= grid.z_min) & (z < grid.z_max)


def _markdown(report: dict, out: Path) -> str:
    lines = [
        "# DexBEV demo report",
        "",
        f"Images {report['image_size'][1]}x{report['image_size'][0]}; BEV {report['bev']['resolution']}^2 over "
        f"{report['bev']['extent']} m, z in [{report['bev']['z_min']}, {report['bev']['z_max']}) m.",
        "",
        "| view | valid 3D points | points inside the BEV volume |",
        "|---|---:|---:|",
    ]
    for name, v in report["views"].items():
        lines.append(f"| {name} | {v['valid_points']:,} | {v['points_in_bev']:,} |")
    lines += [
        "",
        f"BEV occupancy: {report['bev_occupied_cells']:,} cells ({100 * report['bev_occupancy']:.1f}%); "
        f"`bev_from_views` took {report['bev_from_views_ms']:.2f} ms (kernels warm).",
        "",
        "| stage | seconds |",
        "|---|---:|",
    ]
    lines += [f"| {k} | {v:.3f} |" for k, v in report["seconds_per_stage"].items()]
    lines += ["", f"Pictures: {out}/overview.png, bev_rgb.png, bev_height.png, <camera>_vertex.png", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    cfg = load_config("demo", sys.argv[1:] if argv is None else argv)
    report = run(cfg)
    print(_markdown(report, Path(cfg.out_dir)))
    return 0


if __name__ == "__main__":
    from dexbev.cli import run_cli

    raise SystemExit(run_cli(main))
