"""The training loss after the same steps, this checkout against an older commit (the issue's "within 2%").

    .venv/bin/python benchmarks/loss_check.py [--against 6cd7f18] [--seeds 0,1] [--steps 400]

``dexbev.policies.flow.training.train`` itself, run by each commit in its own process on its own cache (built by its
own code from the same 4 ``sim_lift_panda_100`` demos), from the same seed, on one thread: ``suite_dexbev`` for
``--steps`` steps and ``dexbev`` (``demo``'s config) for half as many. A third run, the control, is the older commit
again with oneDNN's convolutions off (``torch.backends.mkldnn.enabled = False``): the same maths by other kernels,
so its distance from the older commit is what float rounding alone does to the loss at this size.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from training import old_and_new, run_in_tree, tree_import

#: (label, experiment, overrides, dataset, steps as a fraction of --steps)
RUNS = (
    ("suite_dexbev", "suite_dexbev", [], "sim_lift_panda_100", 1.0),
    ("dexbev", "demo", ["model=dexbev", "train.init_checkpoint=null"], "sim_lift_panda", 0.5),
)


def one_run(storage: str, label: str, seed: int, steps: int, control: bool) -> dict:
    """Train one case in the checkout ``sys.path`` starts with; its losses, ``final_loss`` and CPU seconds."""
    import torch

    torch.set_num_threads(1)
    if control:
        torch.backends.mkldnn.enabled = False
    from dexbev.config import load_experiment_config
    from dexbev.paths import DatasetPaths
    from dexbev.pipeline import run

    train = tree_import("train", "dexbev.policies.flow.training", "dexbev.train")

    _, experiment, overrides, dataset, _ = next(r for r in RUNS if r[0] == label)
    run(dataset, storage, ["source.n_episodes=4"], stages=("raw", "aligned", "cache"), progress=False)
    settings = [
        f"train.steps={steps}",
        f"train.seed={seed}",
        "++train.max_minutes=null",
        "++train.checkpoint_every=0",
        "++train.log_images_every=0",
    ]
    exp = load_experiment_config(experiment, overrides + settings)
    with tempfile.TemporaryDirectory() as out:
        result = train(exp, [DatasetPaths(storage, dataset).cache], out, progress=False)
    return {k: result[k] for k in ("losses", "final_loss", "seconds")}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", default="6cd7f18")
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument(
        "--one", nargs=5, metavar=("STORAGE", "LABEL", "SEED", "STEPS", "CONTROL"), help=argparse.SUPPRESS
    )
    args = parser.parse_args(argv)
    if args.one:
        storage, label, seed, steps, control = args.one
        print(json.dumps(one_run(storage, label, int(seed), int(steps), control == "1")))
        return 0
    rows = []
    with tempfile.TemporaryDirectory(prefix="dexbev-loss-check-") as tmp, old_and_new(args.against, Path(tmp)) as trees:
        for label, *_, fraction in RUNS:
            for seed in [int(s) for s in args.seeds.split(",")]:
                steps = max(2, int(args.steps * fraction))
                found = {}
                for name, tree, control in (
                    ("old", trees["old"], 0),
                    ("new", trees["new"], 0),
                    ("control", trees["old"], 1),
                ):
                    storage = f"{tmp}/storage-{'new' if name == 'new' else 'old'}"
                    cmd = [__file__, "--one", storage, label, str(seed), str(steps), str(control)]
                    found[name] = json.loads(run_in_tree(name, tree, cmd).strip().splitlines()[-1])
                old = found["old"]
                rows.append((label, seed, steps, *(_row(old, found[n]) for n in ("new", "control"))))
    sys.path.insert(0, str(Path(__file__).parent))
    import _common

    print(f"\n`final_loss` (the mean of the last tenth of the steps), {args.against} against this checkout\n")
    _common.print_table(
        [
            "model",
            "seed",
            "steps",
            "new: final_loss (vs old, first step that differs)",
            "control: final_loss (vs old, first step that differs)",
        ],
        rows,
    )
    return 0


def _row(old: dict, other: dict) -> str:
    first = next((i for i, (a, b) in enumerate(zip(old["losses"], other["losses"])) if a != b), None)
    change = 100 * (other["final_loss"] - old["final_loss"]) / old["final_loss"]
    return f"{other['final_loss']:.4f} against {old['final_loss']:.4f} ({change:+.2f}%, step {first})"


if __name__ == "__main__":
    raise SystemExit(main())
