"""Closed-loop evaluation speed on one core, printed as a table (median of repeats; ratio vs physics only).

    .venv/bin/python benchmarks/eval.py [--repeats 3] [--steps 120] [--robot panda]

Lift with 2 cameras at 128², the same seed for every row, in one process:

* physics only: the benchmark's step with zero actions, no rendering (the floor every row shares). It is
  ``OscStepper`` (``dexbev/sim/osc_stepper.py``), which reproduces robosuite's step without its per-substep
  Python; robosuite's own ``env.step`` is the next row, for reference;
* render every step: what evaluation did before this issue (the observation of every control step rendered);
* the evaluation loop: ``dexbev.evaluation.runner``'s controller (BEV build + a policy sample every
  ``replan_steps`` steps, renders only then, the ``ChunkTracker`` on every step) with a freshly
  initialised policy of ``conf/model/small.yaml`` (the weights do not change the cost).
"""

from __future__ import annotations

import argparse
import statistics
import time

import _common  # first: it sets the thread counts before numpy and torch load
import numpy as np
from omegaconf import OmegaConf

from dexbev.config import load_config
from dexbev.evaluation.adapter import policy_controller
from dexbev.policy import FlowPolicy, PolicyConfig
from dexbev.sim.benchmark import BenchmarkEnv

_common.pin_one_core()

BEV = {
    "frame": "roi_bottom_center",
    "roi": {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]},
    "extent": 1.5,
    "resolution": 224,
    "z_min": -0.05,
    "z_max": 1.0,
}


def steps_per_second(env, step, steps: int, seed: int) -> float:
    env.reset(seed, "camera+layout", render=True)
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - start)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--replan", type=int, default=8)
    parser.add_argument(
        "--robosuite-step",
        action="store_true",
        help="every row on robosuite's own env.step instead of OscStepper (the loop before it)",
    )
    args = parser.parse_args(argv)
    model_cfg = OmegaConf.to_container(load_config("model/small").model, resolve=True)
    model = FlowPolicy(PolicyConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in model_cfg.items()})).eval()
    rows = {
        "physics only (no rendering)": [],
        "robosuite's own env.step (no rendering)": [],
        "render every step (before)": [],
        "evaluation loop": [],
    }
    with BenchmarkEnv("lift", args.robot, osc_stepper=not args.robosuite_step) as env:
        zero = np.zeros(7 * len(env.arm_order))
        controller = policy_controller(model, ["lift the red cube"], BEV, env, 0.1, args.replan)
        state = {}

        def loop_step():
            obs = state.get("obs") or env.observation(render=True)
            state["obs"], _ = env.step(controller.act(obs)[0], render=controller.needs_images)

        for r in range(args.repeats):
            rows["physics only (no rendering)"].append(
                steps_per_second(env, lambda: env.step(zero, render=False), args.steps, r)
            )
            env.use_osc_stepper = False  # takes effect at the next reset
            rows["robosuite's own env.step (no rendering)"].append(
                steps_per_second(env, lambda: env.step(zero, render=False), args.steps, r)
            )
            env.use_osc_stepper = not args.robosuite_step
            rows["render every step (before)"].append(
                steps_per_second(env, lambda: env.step(zero, render=True), args.steps, r)
            )
            controller.reset(r)
            state.clear()
            rows["evaluation loop"].append(steps_per_second(env, loop_step, args.steps, r))
    floor = statistics.median(rows["physics only (no rendering)"])
    print(
        f"Lift / {args.robot}, 2 cameras at {env.image_size[0]}x{env.image_size[1]}, one core, {args.steps} steps, "
        f"median of {args.repeats}; replan every {args.replan} steps\n"
    )
    medians = {name: statistics.median(values) for name, values in rows.items()}
    _common.print_table(
        ["loop", "steps/s", "time / physics only"], [(n, f"{v:.1f}", f"{floor / v:.2f}") for n, v in medians.items()]
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
