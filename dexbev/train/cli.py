"""``python -m dexbev.train <experiment>``, and the same under ``torchrun`` for data-parallel runs."""

from __future__ import annotations

import argparse
import datetime as dt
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
from dexbev.policies.runs import CUT_OFF_FILE, STOP_AT_ENV, TrainingCutOff, one_training_at_a_time
from dexbev.train.experiment import restore_run, train_experiment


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
    cut_off = Path(out_dir) / CUT_OFF_FILE
    if cut_off.is_file():  # the processes stopped at the stop time: process 0 left word
        raise TrainingCutOff(json.loads(cut_off.read_text())["message"])
    result = json.loads((Path(out_dir) / "result.json").read_text())
    result["losses"] = json.loads((Path(out_dir) / "losses.json").read_text())
    return result


#: ``python -m dexbev.train``'s exit status for a run cut off at ``--stop-at`` (EX_TEMPFAIL: run it again).
CUT_OFF_STATUS = 75


def parse_stop_time(text: str) -> float:
    """``--stop-at``: a local date and time (``2026-12-25 10:45``, ISO 8601) or a time of today (``10:45``), as Unix
    seconds."""
    try:
        when = dt.datetime.fromisoformat(text)
    except ValueError:
        try:
            clock = dt.time.fromisoformat(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"not a date and time (2026-12-25 10:45) or a time (10:45): {text!r}"
            ) from None
        when = dt.datetime.combine(dt.date.today(), clock)
    return when.timestamp()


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
    parser.add_argument(
        "--stop-at",
        type=parse_stop_time,
        default=None,
        help="stop at the first resume state after this local time (2026-12-25 10:45, or 10:45 today) and exit "
        f"{CUT_OFF_STATUS}; the same command resumes it",
    )
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. train.steps=100")
    args = parser.parse_intermixed_args(sys.argv[1:] if argv is None else argv)
    exp = load_experiment_config(args.experiment, args.overrides)
    storage = args.storage or default_storage()
    out = args.out or storage / "training" / exp.name
    rank = int(os.environ.get("RANK", 0))
    if args.stop_at is not None:
        os.environ[STOP_AT_ENV] = repr(args.stop_at)  # torchrun's processes inherit it
    if rank == 0:
        (out / CUT_OFF_FILE).unlink(missing_ok=True)  # an earlier session's word
    try:
        result = _train(exp, args, storage, out, rank)
    except TrainingCutOff as cut_off:
        if torch.distributed.is_initialized():  # a process under torchrun: it ends cleanly, its launcher says why
            torch.distributed.barrier()  # gloo's teardown hangs in a process whose peer has already gone
            torch.distributed.destroy_process_group()
            return 0
        print(cut_off, file=sys.stderr)
        return CUT_OFF_STATUS
    if rank == 0:
        print(json.dumps({k: v for k, v in result.items() if k != "losses"}, indent=2))
    if torch.distributed.is_initialized():
        torch.distributed.destroy_process_group()
    return 0


def _train(exp, args: argparse.Namespace, storage: Path, out: Path, rank: int) -> dict:
    if exp.get("restore_from"):  # a committed run: copied, not trained (as the training_run asset does)
        return restore_run(exp, out)
    nproc = TrainConfig.of(exp).nproc_per_node
    if nproc > 1 and "WORLD_SIZE" not in os.environ and not args.caches:  # not yet under torchrun: start it
        return train_distributed(exp.name, args.overrides, storage, out, nproc)
    if args.caches:
        with one_training_at_a_time(out, rank):
            return train(exp, args.caches.split(","), out)
    return train_experiment(exp, [dataset_paths(storage, load_dataset_config(d)) for d in exp.datasets], out)
