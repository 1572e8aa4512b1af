"""``python -m dexbev.train <experiment>``, and the same under ``torchrun`` for data-parallel runs."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import torch

from dexbev.config import TrainConfig, load_experiment_config
from dexbev.data.checks import load_dataset_config
from dexbev.data.stages import dataset_paths
from dexbev.paths import default_storage
from dexbev.policies.flow.training import train
from dexbev.policies.runs import one_training_at_a_time
from dexbev.train.experiment import train_experiment


def train_distributed(
    exp_name: str, overrides: list[str], storage: str | Path, out_dir: str | Path, nproc: int, conf: Path | None = None
) -> dict:
    """Train ``exp_name`` on its datasets under ``storage`` with ``torchrun`` and ``nproc`` processes (DDP, of
    either family), as ``python -m dexbev.train`` does for ``train.nproc_per_node`` > 1."""
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        f"--nproc-per-node={int(nproc)}",
        "-m",
        "dexbev.train",
        exp_name,
        "--out",
        str(out_dir),
        "--storage",
        str(storage),
        *overrides,
    ]
    env = {**os.environ, **({"DEXBEV_CONF_DIR": str(conf)} if conf else {})}
    subprocess.run(cmd, check=True, env=env)
    result = json.loads((Path(out_dir) / "result.json").read_text())
    result["losses"] = json.loads((Path(out_dir) / "losses.json").read_text())
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m dexbev.train", description="Train a policy for an experiment (conf/experiment/<name>.yaml)."
    )
    parser.add_argument("experiment")
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default <storage>/training/<experiment>)"
    )
    parser.add_argument("--storage", type=Path, default=None, help="storage root (default $DEXBEV_STORAGE)")
    parser.add_argument(
        "--caches", default=None, help="comma-separated BEV cache folders of a flow model (default: its datasets')"
    )
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. train.steps=100")
    args = parser.parse_intermixed_args(sys.argv[1:] if argv is None else argv)
    exp = load_experiment_config(args.experiment, args.overrides)
    storage = args.storage or default_storage()
    out = args.out or storage / "training" / exp.name
    nproc = TrainConfig.of(exp).nproc_per_node
    if nproc > 1 and "WORLD_SIZE" not in os.environ and not args.caches:  # not yet under torchrun: start it
        result = train_distributed(exp.name, args.overrides, storage, out, nproc)
    elif args.caches:
        with one_training_at_a_time(out, int(os.environ.get("RANK", 0))):
            result = train(exp, args.caches.split(","), out)
    else:
        result = train_experiment(exp, [dataset_paths(storage, load_dataset_config(d)) for d in exp.datasets], out)
    if int(os.environ.get("RANK", 0)) == 0:
        print(json.dumps({k: v for k, v in result.items() if k != "losses"}, indent=2))
    if torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()
    return 0
