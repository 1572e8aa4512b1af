"""What makes a training run the same run: its resume key, the resume state written every
``train.checkpoint_every`` steps, a finished run found again, the checkpoint a fine-tuning run starts from, the
processes of a data-parallel run, and a run cut off at its stop time (a session's end)."""

from __future__ import annotations

import fcntl
import json
import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf

from dexbev.config import TrainConfig, config_hash
from dexbev.io import atomic_path, file_sha256, write_json
from dexbev.paths import project_path

#: Training settings that change how a run executes, not what it computes (left out of the resume key).
EXECUTION_KEYS = ("workers", "nproc_per_node", "checkpoint_every", "max_minutes", "log_images_every")
#: Wall-clock time (Unix seconds) at which a training stops at its next resume state. ``python -m dexbev.train
#: --stop-at`` sets it, for itself and the processes ``torchrun`` starts; a session's queue uses it for its end.
STOP_AT_ENV = "DEXBEV_TRAIN_STOP_AT"
#: Written to the run's folder by a run cut off at its stop time (what ``torchrun``'s launcher reports).
CUT_OFF_FILE = "cut_off.json"
#: Steps timed before a run with a time budget (``train.max_minutes``) shortens its schedule to fit it.
TIMING_STEPS = 50


def process_group(exp: DictConfig) -> tuple[int, int]:
    """This process's rank and the number of processes (``torchrun``'s environment; 0 and 1 without it), their
    group started (gloo on CPUs). A data-parallel run's schedule is its steps: ``train.max_minutes`` is refused, as
    each process would time its own budget and they would part ways."""
    rank, world = int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))
    if world > 1:
        if TrainConfig.of(exp).max_minutes:
            raise ValueError(
                f"experiment {exp.name!r}: train.max_minutes under torchrun ({world} processes) would let each process "
                "time its own schedule; set train.steps and max_minutes: null"
            )
        if not torch.distributed.is_initialized():
            torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return rank, world


def seconds_of_every_process(seconds: float, world: int) -> float:
    """``seconds`` of CPU time of this process summed over the ``world`` processes of the run."""
    if world == 1:
        return float(seconds)
    total = torch.tensor([float(seconds)], dtype=torch.float64)
    torch.distributed.all_reduce(total)
    return float(total)


def model_identity(model_cfg) -> dict:
    """The model config as a run's key sees it: everything but ``family``, which names the code that trains it
    (a key's meaning does not change when its family is named)."""
    model = OmegaConf.to_container(model_cfg, resolve=True)
    return {k: v for k, v in model.items() if k != "family"}


def finished_run(out: Path, key: str) -> dict | None:
    """The result of a finished run in ``out`` whose checkpoint has ``key``, else None."""
    checkpoint, result = out / "checkpoint.pt", out / "result.json"
    if not (checkpoint.exists() and result.exists() and (out / "losses.json").exists()):
        return None
    if torch.load(checkpoint, map_location="cpu", weights_only=True).get("key") != key:
        return None
    done = json.loads(result.read_text())
    done.update(losses=json.loads((out / "losses.json").read_text()), reused=True)
    return done


def resume_key(exp: DictConfig, indexes: list[dict]) -> str:
    """What a resume state must match: the model, the training settings that change the result, the caches."""
    train_cfg = {k: v for k, v in OmegaConf.to_container(exp.train, resolve=True).items() if k not in EXECUTION_KEYS}
    if train_cfg.get("init_checkpoint"):  # the starting weights by content, not by name
        init = project_path(train_cfg["init_checkpoint"])
        train_cfg["init_checkpoint"] = file_sha256(init) if init.is_file() else str(init)
    return config_hash(
        {"model": model_identity(exp.model), "train": train_cfg, "caches": [idx["config_hash"] for idx in indexes]}
    )


def save_resume(
    path: Path,
    key: str,
    model,
    ema,
    optimiser,
    losses: list[float],
    aug_generator: torch.Generator,
    total_steps: int,
    seconds: float,
) -> None:
    """The run's state after ``len(losses)`` steps, with the CPU ``seconds`` it has used in all (the budget's clock
    counts across resumes)."""
    with atomic_path(path) as tmp:
        torch.save(
            {
                "key": key,
                "total_steps": int(total_steps),
                "seconds": float(seconds),
                "model": model.state_dict(),
                "ema": ema.state_dict(),
                "optimiser": optimiser.state_dict(),
                "losses": torch.tensor(losses, dtype=torch.float64),
                "rng": torch.get_rng_state(),
                "aug_rng": aug_generator.get_state(),
            },
            tmp,
        )


def load_resume(path: Path, key: str) -> dict | None:
    """The saved state when ``path`` exists and belongs to this run (same ``resume_key``), else None."""
    if not path.exists():
        return None
    state = torch.load(path, map_location="cpu", weights_only=True)
    if state.get("key") != key:
        print(f"{path}: written by a run with other settings or data; training from scratch")
        return None
    state["losses"] = state["losses"].tolist()
    return state


@contextmanager
def one_training_at_a_time(out: str | Path, rank: int = 0):
    """Hold ``out``'s training lock (``.train.lock``, one per rank) while a run trains there: two processes writing
    one resume state would corrupt each other's run. A second training of the same folder says who holds it and
    waits; it then finds the run finished (reused) or resumes from where the first stopped."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f".train.lock.{rank}", "a+") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            holder = lock.read().strip() or "another process"
            print(f"{out}: {holder} is training here; waiting for it to finish", file=sys.stderr, flush=True)
            fcntl.flock(lock, fcntl.LOCK_EX)
        lock.seek(0)
        lock.truncate()
        lock.write(f"pid {os.getpid()}\n")
        lock.flush()
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


class TrainingCutOff(Exception):
    """A training that stopped at its stop time right after writing its resume state: rerun it to go on."""


def stop_time() -> float | None:
    """This process's stop time (``STOP_AT_ENV``), or None: train to the end."""
    value = os.environ.get(STOP_AT_ENV, "")
    return float(value) if value else None


def stop_at_the_stop_time(out: Path, rank: int, world: int, steps_done: int, total: int) -> None:
    """Called by every process right after a resume state is written (the processes are at the same step): past
    the stop time, process 0 writes ``CUT_OFF_FILE`` and every process raises ``TrainingCutOff``. The processes
    agree (a maximum over them) so none is left waiting in the next step's gradient exchange."""
    stop = stop_time()
    if stop is None:
        return
    due = torch.tensor([float(time.time() >= stop)])
    if world > 1:
        torch.distributed.all_reduce(due, op=torch.distributed.ReduceOp.MAX)
    if not due.item():
        return
    when = time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(stop))
    message = (
        f"{out}: cut off at its stop time ({when}) after {steps_done} of {total} steps; its resume state "
        f"{out / 'resume.pt'} holds them: rerun the same command to go on from there"
    )
    if rank == 0:
        write_json(out / CUT_OFF_FILE, {"steps_done": steps_done, "total_steps": total, "message": message})
    raise TrainingCutOff(message)
