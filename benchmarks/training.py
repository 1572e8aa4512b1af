"""Training and inference cost on one core, this checkout against an older commit in the same run (median of repeats).

    .venv/bin/python benchmarks/training.py [--against 6cd7f18] [--repeats 3] [--steps 12]

A training step as ``dexbev.policies.flow.training.run_loop`` takes it, split into its parts, in CPU time of one thread
on one pinned core: the batch from the BEV cache (``BevCacheDataset`` through the training's loader: decoding, the
vertex maps), the augmentation (``train.augment``), and the model's step (loss, backward, clipping, AdamW, the weights'
moving average). Each experiment's model and training settings are its config's (``setup_run``, so the
normalisation is fitted on the cache as a real run's is).

Inference: ms per chunk on a live Lift observation (seed 1000, ``camera+layout``, two 128² RGB-D cameras), one
thread: the committed ``result_dexbev`` through ``dexbev.policies.load(...).act()`` (the deployed path: the BEV, the
robot layer, the views, the flow sampling) and a fresh ``dexbev`` model (``demo``'s config, fitted on its cache)
through ``PolicyChunks``, as the evaluation loop calls it; and the BEV build alone (``bev_from_views``).

The older commit is checked out in a temporary git worktree; each tree builds its own small caches with its own
code (``sim_lift_panda`` and ``sim_lift_panda_100``, 3 demos) and is measured in its own process, the two trees in
turn, ``--repeats`` times. The table gives each tree's median and the ratio of the medians.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: (label, experiment, overrides, dataset its cache is built from)
CASES = (
    ("dexbev", "demo", ["model=dexbev", "train.init_checkpoint=null"], "sim_lift_panda"),
    ("dexbev_bev", "demo", ["model=dexbev_bev", "train.init_checkpoint=null"], "sim_lift_panda"),
    ("ablation_2d", "demo", ["model=ablation_2d", "train.init_checkpoint=null"], "sim_lift_panda"),
    ("suite_dexbev", "suite_dexbev", [], "sim_lift_panda_100"),
)
HERE = Path(__file__).resolve().parents[1]


def measure(storage: str, steps: int, labels: list[str]) -> dict:
    """{label: {load, augment, model (ms per sample), samples_per_cpu_s}} in the checkout ``sys.path`` starts with."""
    import torch

    torch.set_num_threads(1)
    from omegaconf import OmegaConf

    from dexbev.config import load_experiment_config
    from dexbev.data.cache import load_cache_index
    from dexbev.paths import DatasetPaths
    from dexbev.pipeline import run

    augment_batch = tree_import("augment_batch", "dexbev.policies.flow.augment", "dexbev.policy.augment")
    setup_run = tree_import("setup_run", "dexbev.policies.flow.training", "dexbev.train.loop")

    out = {}
    for label, experiment, overrides, dataset in CASES:
        if label not in labels:
            continue
        run(dataset, storage, ["source.n_episodes=3"], stages=("raw", "aligned", "cache"), progress=False)
        root = DatasetPaths(storage, dataset).cache
        exp = load_experiment_config(experiment, overrides)
        with tempfile.TemporaryDirectory() as tmp:
            r = setup_run(exp, [root], [load_cache_index(root)], Path(tmp), 0, 1)
        augment = OmegaConf.to_container(exp.train.augment, resolve=True) if exp.train.get("augment") else {}
        grid = r.ds.indexes[0]["grid"]
        cell = float(grid["extent"]) / int(grid["resolution"])
        parts: dict[str, list[float]] = {"load": [], "augment": [], "model": []}
        batches = iter(())
        r.model.train()
        for step in range(steps + 1):
            t0 = time.process_time()
            batch = next(batches, None)
            if batch is None:
                batches = iter(r.loader)
                batch = next(batches)
            t1 = time.process_time()
            if augment:
                batch = augment_batch(batch, augment, cell, r.aug_generator, r.model.cfg.tcp_cameras)
            t2 = time.process_time()
            loss = r.model.loss(batch)
            r.optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(r.model.parameters(), 1.0)
            r.optimiser.step()
            r.ema.update_parameters(r.model)
            t3 = time.process_time()
            if step:  # the first step warms the allocators and the loader's caches
                size = len(batch["proprio"])
                for key, seconds in (("load", t1 - t0), ("augment", t2 - t1), ("model", t3 - t2)):
                    parts[key].append(1000 * seconds / size)
        ms = {k: statistics.median(v) for k, v in parts.items()}
        out[label] = {**ms, "samples_per_cpu_s": 1000 / sum(ms.values())}
        if label == "dexbev" and "inference" in labels:
            out["inference"] = inference(r.model, root, steps)
    return out


def inference(dexbev_model, dexbev_cache: str, repeats: int) -> dict:
    """{act_result_dexbev, chunk_dexbev, bev_build} ms on a live Lift observation (see the module's doc)."""
    import torch

    from dexbev.data.cache import load_cache_index
    from dexbev.geometry import CameraView, bev_from_views, invert_transform

    PolicyChunks = tree_import("PolicyChunks", "dexbev.policies.flow.observation", "dexbev.policy.observation")
    from dexbev.serve import bev_frame_of
    from dexbev.sim.benchmark import BenchmarkEnv, deploy_observation

    torch.set_num_threads(1)
    index = load_cache_index(dexbev_cache)

    def median_ms(fn) -> float:
        fn()
        times = []
        for _ in range(repeats):
            start = time.process_time()
            fn()
            times.append(1000 * (time.process_time() - start))
        return statistics.median(times)

    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "camera+layout", render=True)
        checkpoint = HERE / "checkpoints" / "result_dexbev" / "checkpoint.pt"
        T_world_bev = bev_frame_of("sim_lift_panda_100", checkpoint)
        deployed = deployed_policy(checkpoint, env.robot.name, T_world_bev)
        raw = deploy_observation(obs, env.robot)
        chunks = PolicyChunks(dexbev_model.eval(), index["tasks"], index["grid"], env.robot, index.get("objects", []))
        T_bev_world = invert_transform(T_world_bev)
        views = [
            CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
            for c in obs["images"]
        ]
        return {
            "act_result_dexbev": median_ms(lambda: deployed.act(raw)),
            "chunk_dexbev": median_ms(lambda: chunks(obs, T_world_bev)),
            "bev_build": median_ms(lambda: bev_from_views(views, chunks.grid)),
        }


def run_in_tree(name: str, tree: Path, args: list[str], pin: bool = False) -> str:
    """``python <args>`` with ``tree``'s dexbev first on the path, in ``tree``, one thread (``pin``: on core 0); its
    stdout."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = (["taskset", "-c", "0"] if pin else []) + [sys.executable, *args]
    done = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{name} tree ({tree}) failed:\n{done.stderr[-3000:]}")
    return done.stdout


def tree_import(name: str, module: str, before_families: str):
    """``name`` from ``module`` of the tree on the path, or from ``before_families`` in an older tree (one written
    before the policy code moved into ``dexbev.policies``), so the same measurement runs in both trees."""
    import importlib

    try:
        return getattr(importlib.import_module(module), name)
    except ModuleNotFoundError:
        return getattr(importlib.import_module(before_families), name)


def deployed_policy(checkpoint, robot: str, T_world_bev):
    """``load(checkpoint, robot, T_world_bev=...)`` of the tree on the path (``dexbev.policies``, or ``dexbev.policy``
    in a tree before the policy families)."""
    return tree_import("load", "dexbev.policies", "dexbev.policy")(checkpoint, robot, T_world_bev=T_world_bev)


@contextlib.contextmanager
def old_and_new(ref: str, tmp: Path):
    """``{"old": a git worktree of ref under tmp, "new": this checkout}``; the worktree is removed afterwards."""
    old = tmp / "old"
    subprocess.run(
        ["git", "-C", str(HERE), "worktree", "add", "--detach", "-f", str(old), ref], check=True, capture_output=True
    )
    try:
        yield {"old": old, "new": HERE}
    finally:
        subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(old)], check=False)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--against", default="6cd7f18", help="the older commit (default: before issue 35's training work)"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=12)
    parser.add_argument("--cases", default=",".join([c[0] for c in CASES] + ["inference"]))
    parser.add_argument("--measure", metavar="STORAGE", help=argparse.SUPPRESS)  # one tree's measurement, as JSON
    args = parser.parse_args(argv)
    labels = args.cases.split(",")
    if args.measure:
        print(json.dumps(measure(args.measure, args.steps, labels)))
        return 0
    found: dict[str, list[dict]] = {"old": [], "new": []}
    with (
        tempfile.TemporaryDirectory(prefix="dexbev-training-bench-") as tmp,
        old_and_new(args.against, Path(tmp)) as trees,
    ):
        for _ in range(args.repeats):
            for name, tree in trees.items():
                measured = [__file__, "--measure", f"{tmp}/storage-{name}", "--steps", str(args.steps)]
                out = run_in_tree(name, tree, measured + ["--cases", args.cases], pin=True)
                found[name].append(json.loads(out.strip().splitlines()[-1]))
    sys.path.insert(0, str(Path(__file__).parent))
    import _common

    rows = []
    for label in [c[0] for c in CASES if c[0] in labels]:
        med = {n: {k: statistics.median(r[label][k] for r in found[n]) for k in found[n][0][label]} for n in found}
        old, new = med["old"], med["new"]
        rows.append(
            (
                label,
                *(f"{old[k]:.2f} / {new[k]:.2f}" for k in ("load", "augment", "model")),
                f"{old['samples_per_cpu_s']:.1f}",
                f"{new['samples_per_cpu_s']:.1f}",
                f"{new['samples_per_cpu_s'] / old['samples_per_cpu_s']:.2f}x",
            )
        )
    print(
        f"\none core, CPU ms per sample (old / new), {args.against} against this checkout, median of {args.repeats}\n"
    )
    _common.print_table(
        ["model", "load", "augment", "model step", f"samples/CPU-s {args.against}", "samples/CPU-s now", "ratio"], rows
    )
    if "inference" in labels and "inference" in found["new"][0]:
        med = {
            n: {k: statistics.median(r["inference"][k] for r in found[n]) for k in found[n][0]["inference"]}
            for n in found
        }
        names = {
            "act_result_dexbev": "committed `result_dexbev`, `load().act()`",
            "chunk_dexbev": "fresh `dexbev`, `PolicyChunks`",
            "bev_build": "the BEV build alone (2 cameras -> the dataset's grid)",
        }
        print(f"\nInference, CPU ms per chunk, one thread, median of {args.repeats} runs of {args.steps}\n")
        _common.print_table(
            ["path", args.against, "now", "ratio"],
            [
                (names[k], f"{med['old'][k]:.1f}", f"{med['new'][k]:.1f}", f"{med['old'][k] / med['new'][k]:.2f}x")
                for k in names
            ],
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
