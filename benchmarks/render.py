"""The renderer's lighter meshes against the full ones: agreement on the robot's pixels, and render time.

    .venv/bin/python benchmarks/render.py [--tasks lift,stack] [--robots panda,ur5e] [--seeds 3] [--every 15]

Each task x robot runs the scripted expert under camera+layout mutations and renders every ``--every``-th
state twice in the same process, full meshes (the reference) and ``dexbev.sim.render_mesh.RENDER_MESHES``.
The gate is the depth of >= 99% of the robot's pixels within 5 mm and the robot's segmentation IoU >= 0.98,
on every image that sees the robot; times are the median per frame (all cameras, colour and depth).
"""

from __future__ import annotations

import argparse
from statistics import median

import _common  # first: it sets the thread counts before numpy and torch load

from dexbev.sim.benchmark import load_benchmark
from dexbev.sim.render_check import compare_render_meshes

TASKS = ("lift", "stack", "pick_place", "two_arm_lift")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--robots", default="", help="default: every robot the task runs with")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--every", type=int, default=15)
    args = parser.parse_args(argv)
    _common.pin_one_core()
    rows, failed = [], []
    for task in args.tasks.split(","):
        robots = args.robots.split(",") if args.robots else list(load_benchmark(task).robots)
        for robot in robots:
            if robot not in load_benchmark(task).robots:
                continue
            c = compare_render_meshes(task, robot, seeds=range(7000, 7000 + args.seeds), every=args.every)
            depth, iou = c.worst()
            full, light = median(c.ms_full), median(c.ms_light)
            ok = depth >= 0.99 and iou >= 0.98
            failed += [] if ok else [f"{task}/{robot}"]
            rows.append(
                (
                    f"{task}/{robot}",
                    f"{c.faces_full:,}",
                    f"{c.faces_light:,}",
                    len(c.agreements),
                    f"{depth:.2%}",
                    f"{iou:.4f}",
                    f"{median([a.rgb_mean_abs for a in c.agreements]):.2f}",
                    f"{full:.1f}",
                    f"{light:.1f}",
                    f"{full / light:.2f}x",
                )
            )
    print(f"one core; {args.seeds} expert episodes per row (camera+layout), every {args.every}th state\n")
    _common.print_table(
        [
            "task/robot",
            "faces, full",
            "faces, light",
            "images",
            "worst: robot depth within 5 mm",
            "worst: robot IoU",
            "RGB mean abs diff",
            "ms per frame, full",
            "ms per frame, light",
            "speed-up",
        ],
        rows,
    )
    print("\ngate (>= 99% within 5 mm, IoU >= 0.98):", "passed" if not failed else f"FAILED for {failed}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
