"""Simulated-benchmark speed: env steps/s with 2 cameras (third-person + wrist) at 128^2 and 224^2.

    .venv/bin/python benchmarks/sim.py [--steps N]

Rendering is headless on the CPU (MUJOCO_GL=egl, Mesa llvmpipe): one pass per camera gives colour and
depth, with shadows, reflections, the skybox and MSAA off. The reference row is the same env
stepping without rendering (physics + OSC control only), run in the same process.
"""

from __future__ import annotations

import argparse
import time

import _common  # first: it sets the thread counts before numpy and torch load
import numpy as np

from dexbev.sim.benchmark import BenchmarkEnv


def steps_per_second(env: BenchmarkEnv, steps: int, render: bool, repeats: int = 3) -> float:
    rates = []
    for r in range(repeats):
        env.reset(r, "official")
        action = np.zeros(env.env.action_dim)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(action, render=render)
        rates.append(steps / (time.perf_counter() - start))
    return float(np.median(rates))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--task", default="lift")
    parser.add_argument("--robot", default="panda")
    args = parser.parse_args(argv)
    rows = []
    for size in (128, 224):
        with BenchmarkEnv(args.task, args.robot, image_size=(size, size)) as env:
            if size == 128:
                physics = steps_per_second(env, args.steps, render=False)
            rows.append(
                (f"{args.task}/{args.robot}, 2 cameras RGB-D {size}x{size}", steps_per_second(env, args.steps, True))
            )
    print(f"median of 3 runs of {args.steps} steps; ratio = rendered / physics-only\n")
    table = [(f"{args.task}/{args.robot}, physics + OSC only (reference)", f"{physics:.1f}", "1.00")]
    table += [(name, f"{rate:.1f}", f"{rate / physics:.2f}") for name, rate in rows]
    _common.print_table(["measurement", "steps/s", "ratio"], table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
