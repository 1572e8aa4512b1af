"""What a CPU user of LeRobot would cut first: the training cost per sample of ACT and Diffusion Policy under
LeRobot's own options (image size, ``vision_backbone``, ``dim_model``, encoder layers, U-Net width, batch), each
against today's config in the same process.

    .venv/bin/python benchmarks/lerobot_cost.py [--kinds act,diffusion] [--storage /tmp/dexbev-bench-lerobot]

Each variant is a Hydra override of ``result_lerobot_<kind>`` on the LeRobot export of ``sim_lift_panda`` with 2
demos (built once by the real stages), timed as ``dexbev.train.budget`` times a training: two short real runs
(LeRobot's pre-processor, forward, backward, clip and optimiser step, one thread), their difference over the steps,
so the fixed cost of a run drops out. Screening a variant's success is a training and a tuning-seed evaluation
(docs/baselines.md); this table is only what it costs.
"""

from __future__ import annotations

import argparse

import _common  # first: one thread per library

#: kind -> (label, overrides of result_lerobot_<kind>); the first of each is today's config.
VARIANTS = {
    "act": [
        ("today (96², dim_model 256, 4 encoder layers, batch 8)", []),
        ("64² images", ["model.image_size=[64,64]"]),
        ("2 encoder layers", ["+model.policy.n_encoder_layers=2"]),
        ("dim_model 128, feed-forward 512", ["model.policy.dim_model=128", "model.policy.dim_feedforward=512"]),
        ("batch 32", ["train.batch_size=32"]),
        (
            "64², 2 encoder layers, batch 32",
            ["model.image_size=[64,64]", "+model.policy.n_encoder_layers=2", "train.batch_size=32"],
        ),
    ],
    "diffusion": [
        ("today (96², U-Net 128/256/512, batch 8)", []),
        ("64² images", ["model.image_size=[64,64]"]),
        ("U-Net 64/128/256", ["model.policy.down_dims=[64,128,256]"]),
        ("batch 32", ["train.batch_size=32"]),
        ("64², batch 32", ["model.image_size=[64,64]", "train.batch_size=32"]),
    ],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kinds", default="act,diffusion")
    parser.add_argument("--storage", default="/tmp/dexbev-bench-lerobot")
    parser.add_argument("--steps", default="4,16", help="the two timed runs' steps")
    args = parser.parse_args()
    _common.pin_one_core()
    import os

    os.environ.setdefault("WANDB_MODE", "disabled")
    import torch

    torch.set_num_threads(1)
    from dexbev.config import load_experiment_config
    from dexbev.paths import DatasetPaths
    from dexbev.pipeline import run
    from dexbev.train.budget import cost_per_step

    run("sim_lift_panda", args.storage, ["source.n_episodes=2"], stages=("raw", "aligned"), progress=False)
    steps = tuple(int(s) for s in args.steps.split(","))
    os.environ["DEXBEV_STORAGE"] = args.storage
    rows = []
    for kind in args.kinds.split(","):
        reference = None
        for label, overrides in VARIANTS[kind]:
            exp = load_experiment_config(f"result_lerobot_{kind}", ["datasets=[sim_lift_panda]", *overrides])
            cost = cost_per_step(exp, [DatasetPaths(args.storage, "sim_lift_panda")], steps)
            ms = 1000.0 * cost["seconds_per_step"] / cost["batch_size"]
            reference = reference or ms
            rows.append([kind, label, cost["batch_size"], f"{ms:.1f}", f"{reference / ms:.2f}x"])
    _common.print_table(["policy", "variant", "batch", "CPU ms per sample", "vs today"], rows, [False] * 2 + [True] * 3)


if __name__ == "__main__":
    main()
