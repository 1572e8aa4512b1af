"""BEV input quality on Lift: how well the cube and the table show up, and how much of the BEV stays the same when
a camera moves, per camera resolution, BEV grid and hole-filling radius, under each benchmark condition. Prints a
table and writes a picture sheet.

    python -m dexbev.diagnostics.bev_quality [--seeds 6] [--robot panda] [--out docs/bev_quality.png]

For every tuning seed (5000 + i: ``dexbev.protocol.TUNING``, disjoint from every demo and evaluation seed)
and condition, the benchmark is reset (the arm in its start pose above the cube) and both cameras (agentview and the
wrist camera) are rendered at each resolution. The BEV is built in the table's frame (the RoI bottom
centre of the sim datasets) and scored against the simulator's ground truth:

* ``cube px``: the cube's side in BEV cells;
* ``cube top``: the share of cells inside the cube's top face (shrunk by half a cell) whose height lies
  within 1.5 cm of the face, or above it (the gripper can cover it);
* ``gaps``: the share of the seen table top (within 0.25 m of its centre, the cube's footprint grown
  by 3 cm left out) that is an empty cell between samples: empty, with an occupied cell within 2
  cells on both sides along a row or a column. Regions no camera sees are not gaps;
* ``seen``: the share of the table top (within 0.25 m of its centre) some camera observed;
* ``IoU cam`` / ``IoU mount``: the observed-cell IoU between the BEV of a seed's state under ``official`` and
  under ``camera`` (the third-person camera moved) or ``mount`` (the wrist camera moved on the hand); the state
  is the same, so 1 would be a BEV that does not depend on the cameras;
* ``ms``: the BEV build from the RGB-D images, with the robot's masks and layer, median.

The BEV is the scene BEV of the caches (``dexbev.data.robot_layer``: the robot's pixels left out, its model drawn
as the robot layer); ``--plain`` builds the BEV before it, every camera point kept. The RoI and the height range are
the robot's result dataset's (``conf/eval/result.yaml``): its floor lies below the lowest table the layout draws, so
no layout sample leaves the table off the raster (run 8 in docs/results/2026-12-18_run-8-fixed-camera-test.md: a
-5 cm floor made one BEV in six blind).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from omegaconf import OmegaConf

from dexbev.align.frames import roi_frame
from dexbev.config import load_config
from dexbev.data.checks import load_dataset_config
from dexbev.geometry import BevGrid, bev_consistency, invert_transform
from dexbev.geometry.viz import bev_picture
from dexbev.io import atomic_path
from dexbev.policies.flow.observation import observation_bev
from dexbev.protocol import CONDITIONS, TUNING
from dexbev.sim.benchmark import BenchmarkEnv

CAMERA_SIZES = (128, 256)
#: (extent m, resolution, fill cells): the paper's default, then grids fitted to Lift's RoI.
GRIDS = ((1.5, 224, 0), (0.8, 160, 0), (0.8, 160, 1), (0.6, 128, 0), (0.6, 128, 1), (0.6, 128, 2))


def cube_scores(bev, T_bev_cube: np.ndarray, half: float, table_z: float) -> tuple[float, float]:
    """(cube-top coverage, table-hole share) of one BEV image, against the simulator's cube pose."""
    xc, yc = bev.grid.cell_centers()
    local = np.stack([xc - T_bev_cube[0, 3], yc - T_bev_cube[1, 3]], -1) @ T_bev_cube[:2, :2]
    top = T_bev_cube[2, 3] + half
    inside = (np.abs(local) <= half - bev.grid.cell_size / 2).all(-1)
    seen = np.nan_to_num(bev.height, nan=-1.0) >= top - 0.015
    near = (np.abs(local) <= half + 0.03).all(-1)
    table = (np.hypot(xc, yc) <= 0.25) & ~near
    return float(seen[inside].mean()), float(gap_cells(bev.occupancy)[table].mean()), float(bev.occupancy[table].mean())


def gap_cells(occupied: np.ndarray, reach: int = 2) -> np.ndarray:
    """Empty cells with an occupied cell within ``reach`` cells on both sides, along a row or a column."""

    def within(axis: int, sign: int) -> np.ndarray:
        out = np.zeros_like(occupied)
        for k in range(1, reach + 1):
            out |= np.roll(occupied, sign * k, axis=axis)
        return out

    rows = within(1, 1) & within(1, -1)
    cols = within(0, 1) & within(0, -1)
    return ~occupied & (rows | cols)


def result_bev(robot_name: str) -> dict:
    """The BEV settings (RoI, height range) of ``robot_name``'s result dataset."""
    robots = load_config("eval/result").eval.robots
    if robot_name not in robots:
        raise SystemExit(
            f"bev_quality: no result dataset for robot {robot_name!r} (conf/eval/result.yaml has {list(robots)})"
        )
    return OmegaConf.to_container(load_dataset_config(robots[robot_name]).bev, resolve=True)


def measure(robot_name: str, seeds: int, plain: bool, grids, roi: dict) -> tuple[dict, dict, float]:
    """Scores per (camera size, grid) and condition, the picture sheet's images, and the cube's half side."""
    T_world_bev = roi_frame(roi)
    T_bev_world = invert_transform(T_world_bev)
    scores: dict[tuple, list] = {}
    pictures: dict[tuple, np.ndarray] = {}
    for size in CAMERA_SIZES:
        with BenchmarkEnv("lift", robot_name, image_size=(size, size)) as env:
            half = float(np.max(env.env.cube.size))
            robot = None if plain else env.robot
            for i in range(seeds):
                official = {}
                for condition in CONDITIONS:
                    obs = env.reset(TUNING.start + i, condition)
                    T_bev_cube = T_bev_world @ obs["object_poses"]["cube"]
                    for grid in grids:
                        start = time.perf_counter()
                        scene = observation_bev(obs, T_world_bev, grid, robot)
                        ms = (time.perf_counter() - start) * 1e3
                        cover, holes, seen = cube_scores(scene.image, T_bev_cube, half, 0.0)
                        row = {"cover": cover, "gaps": holes, "seen": seen, "ms": ms}
                        if condition == "official":
                            official[grid] = scene.image
                        elif condition in ("camera", "mount"):
                            row[f"iou_{condition}"] = bev_consistency(official[grid], scene.image).iou
                        scores.setdefault((size, grid), []).append(row)
                        if i == 0:
                            pictures[(size, grid, condition)] = bev_picture(scene.image, scene.robot_top)
                    if i == 0:
                        pictures[(size, "camera", condition)] = obs["images"][env.spec.third_person]
    return scores, pictures, half


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--plain", action="store_true", help="the BEV before the robot layer: every camera point")
    parser.add_argument("--out", default="docs/bev_quality.png")
    args = parser.parse_args(argv)
    bev = result_bev(args.robot)
    grids = [BevGrid(e, r, float(bev["z_min"]), float(bev["z_max"]), f) for e, r, f in GRIDS]
    scores, pictures, half = measure(args.robot, args.seeds, args.plain, grids, bev["roi"])
    cube_side = 2 * half
    print(
        f"BEV input quality, Lift / {args.robot}, {args.seeds} seeds x {len(CONDITIONS)} conditions "
        f"(cube side {cube_side * 100:.1f} cm), {'plain BEV' if args.plain else 'scene BEV with the robot layer'}, "
        f"heights {bev['z_min']} to {bev['z_max']} m\n"
    )
    print("| camera | extent | cells | fill | cube px | cube top | gaps | seen | IoU cam | IoU mount | ms |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for (size, grid), rows in scores.items():
        mean = {
            k: float(np.mean([r[k] for r in rows if k in r]))
            for k in ("cover", "gaps", "seen", "iou_camera", "iou_mount")
        }
        ms = statistics.median(r["ms"] for r in rows)
        print(
            f"| {size}² | {grid.extent:.1f} m | {grid.resolution}² | {grid.fill} | {cube_side / grid.cell_size:.1f} | "
            f"{mean['cover']:.0%} | {mean['gaps']:.1%} | {mean['seen']:.0%} | {mean['iou_camera']:.2f} | "
            f"{mean['iou_mount']:.2f} | {ms:.2f} |"
        )
    write_sheet(args.out, pictures, grids)
    print(f"\nsample BEV images: {args.out}")
    return 0


def write_sheet(path, pictures: dict, grids) -> None:
    """Rows: conditions; columns: the agentview camera, then each grid, for each camera resolution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = [(s, "camera") for s in CAMERA_SIZES[:1]] + [(s, g) for s in CAMERA_SIZES for g in grids]
    fig, axes = plt.subplots(
        len(CONDITIONS), len(columns), figsize=(1.6 * len(columns), 1.75 * len(CONDITIONS)), squeeze=False
    )
    for r, condition in enumerate(CONDITIONS):
        for c, (size, what) in enumerate(columns):
            ax = axes[r, c]
            ax.imshow(pictures[(size, what, condition)], interpolation="nearest")
            ax.set_xticks([]), ax.set_yticks([])
            if r == 0:
                title = (
                    f"camera {size}²"
                    if what == "camera"
                    else f"cam {size}², {what.extent} m\n{what.resolution}², fill {what.fill}"
                )
                ax.set_title(title, fontsize=6)
            if c == 0:
                ax.set_ylabel(condition, fontsize=7)
    fig.tight_layout()

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
