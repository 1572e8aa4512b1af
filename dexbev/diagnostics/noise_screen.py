"""Tuning screen for evaluation settings on seeds that no table reports (5000 and up).

    python -m dexbev.diagnostics.noise_screen CKPT --robot panda --condition camera+layout \
        [--noise-scale 1.0 0.5 0.0] [--replan 8] [--episodes 60]

Runs one checkpoint through ``dexbev.evaluation.runner.run_episodes`` (the evaluation controller of
``conf/eval/result.yaml``, one worker) once per noise scale and prints one JSON line per run. It is how
``eval.noise_scale`` of the result was chosen (run 6 in docs/results/2026-12-16_lift-result-runs-1-6.md); evaluation
seeds 1000-1999 stay untouched.
"""

from __future__ import annotations

import argparse
import json
import time

from omegaconf import OmegaConf

from dexbev.config import load_config
from dexbev.data.checks import load_dataset_config
from dexbev.evaluation.runner import EvalJob, run_episodes
from dexbev.protocol import TUNING

TUNING_SEED = TUNING.start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--condition", default="camera+layout")
    parser.add_argument("--noise-scale", type=float, nargs="+", default=[1.0, 0.5, 0.0])
    parser.add_argument("--replan", type=int, default=None, help="default: conf/eval/result.yaml's replan_steps")
    parser.add_argument("--episodes", type=int, default=60)
    args = parser.parse_args(argv)
    ev = load_config("eval/result").eval
    cfg = load_dataset_config(ev.robots[args.robot])
    bev = OmegaConf.to_container(cfg.bev, resolve=True)
    size = tuple(cfg.source.image_size) if cfg.source.get("image_size") else None
    control = OmegaConf.to_container(ev.control, resolve=True)
    replan = int(args.replan or ev.replan_steps)
    seeds = list(range(TUNING_SEED, TUNING_SEED + args.episodes))
    for scale in args.noise_scale:
        start = time.perf_counter()
        job = EvalJob(
            args.checkpoint,
            str(ev.task),
            args.robot,
            args.condition,
            tuple(seeds),
            bev,
            size,
            replan,
            control,
            noise_scale=scale,
            dataset=str(ev.robots[args.robot]),
        )
        rows = run_episodes(job)
        print(
            json.dumps(
                {
                    "checkpoint": args.checkpoint,
                    "robot": args.robot,
                    "condition": args.condition,
                    "noise_scale": scale,
                    "replan_steps": replan,
                    "successes": sum(r["success"] for r in rows),
                    "episodes": len(rows),
                    "seconds": round(time.perf_counter() - start),
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
