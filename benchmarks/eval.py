"""Closed-loop evaluation speed on one core, printed as a table (median of repeats; ratio vs physics only).

    .venv/bin/python benchmarks/eval.py [--repeats 3] [--steps 120] [--robot panda]

Lift with 2 cameras at 128², the same seed for every row, in one process:

* physics only: the benchmark's step with zero actions, no rendering (the floor every row shares). It is
  ``OscStepper`` (``dexbev/sim/osc_stepper.py``), which reproduces robosuite's step without its per-substep
  Python; robosuite's own ``env.step`` is the next row, for reference;
* render every step: what evaluation did before this issue (the observation of every control step rendered);
* the evaluation loop: ``dexbev.evaluation.runner``'s controller (BEV build + a policy sample every
  ``replan_steps`` steps, renders only then, the ``ChunkTracker`` on every step) with a freshly
  initialised policy of ``conf/model/small.yaml`` (the weights do not change the cost);
* the same loop with each result model (the committed ``checkpoints/result_*``, in the Lift result datasets' BEV
  frame and raster, at their evaluation settings) and with LeRobot's ACT and Diffusion Policy
  (``dexbev.policies.lerobot.controller``: a chunk every ``n_action_steps``, images rendered only for the
  observations the policy's queues read; freshly initialised, on ``sim_lift_panda``'s LeRobot export).

    .venv/bin/python benchmarks/eval.py --models         # adds the result-model and baseline rows
"""

from __future__ import annotations

import argparse
import statistics
import time

import _common  # first: it sets the thread counts before numpy and torch load
import numpy as np
from omegaconf import OmegaConf

from dexbev.config import load_config
from dexbev.policies.flow import FlowPolicy, PolicyConfig
from dexbev.policies.flow.controller import policy_controller
from dexbev.policies.runs import model_identity
from dexbev.sim.benchmark import BenchmarkEnv

_common.pin_one_core()

BEV = {
    "frame": "roi_bottom_center",
    "roi": {"center": [0.0, 0.0, 0.95], "size": [0.8, 0.8, 0.3]},
    "extent": 1.5,
    "resolution": 224,
    "z_min": -0.05,
    "z_max": 1.0,
    "robot_layer": True,  # small.yaml reads the robot layer (issue 19); without it the loop had no `bev_robot`
}


def steps_per_second(env, step, steps: int, seed: int) -> float:
    env.reset(seed, "camera+layout", render=True)
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - start)


def policy_loop(env, controller):
    """One control step of ``controller`` per call, rendering what it asks for (as ``rollout`` does)."""
    state = {}

    def step():
        obs = state.get("obs") or env.observation(render=True)
        state["obs"], _ = env.step(controller.act(obs)[0], render=controller.needs_images)

    return step


def model_controllers(env, storage: str, replan: int) -> dict:
    """The result models' controllers (committed checkpoints) and the LeRobot baselines' (fresh weights)."""
    from dexbev.data.checks import load_dataset_config
    from dexbev.paths import project_path
    from dexbev.policies.flow.checkpoint import load_policy
    from dexbev.policies.lerobot.controller import LeRobotController

    eval_cfg = load_config("eval/result").eval
    bev = OmegaConf.to_container(load_dataset_config(eval_cfg.robots[env.robot.name]).bev, resolve=True)
    out = {}
    for name in ("result_dexbev", "result_dexbev_bev", "result_ablation_2d"):
        model, state = load_policy(project_path(f"checkpoints/{name}/checkpoint.pt"))
        out[name] = policy_controller(
            model, state["tasks"], bev, env, float(state["chunk_spacing"]), int(eval_cfg.replan_steps),
            OmegaConf.to_container(eval_cfg.control), state.get("objects", []), state.get("grid"),
            float(eval_cfg.noise_scale),
        )  # fmt: skip
    for kind in ("act", "diffusion"):
        exp, _, _, _, policy, pre, post = _common.lerobot_baseline(kind, storage)
        record = {"cameras": list(exp.model.cameras), "image_size": list(exp.model.image_size), "tasks": []}
        out[f"lerobot_{kind}"] = LeRobotController(policy.eval(), pre, post, record, env.robot, bev)
    return out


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
    parser.add_argument("--models", action="store_true", help="also time the result models and the baselines")
    parser.add_argument("--storage", default="outputs/bench")
    args = parser.parse_args(argv)
    model_cfg = model_identity(load_config("model/small").model)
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

        controllers = model_controllers(env, args.storage, args.replan) if args.models else {}
        for name in controllers:
            rows[f"evaluation loop, {name}"] = []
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
            for name, other in controllers.items():
                other.reset(r)
                rows[f"evaluation loop, {name}"].append(steps_per_second(env, policy_loop(env, other), args.steps, r))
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
