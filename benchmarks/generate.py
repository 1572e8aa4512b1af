"""Demo generation: CPU time per recorded frame, before (full meshes, lerobot's writer) and after, in one process.

    .venv/bin/python benchmarks/generate.py [--task lift] [--robot panda] [--episodes 2] [--repeats 3]

Each row records the same expert episodes (same seeds) with two RGB-D cameras and writes them as a LeRobot
dataset in a temporary folder; the cost is CPU time (``time.process_time``: every thread of the process, Mesa's
rasteriser included) per recorded frame, from the episode's reset to its frames in the dataset, the median of
``--repeats`` rounds that alternate the variants. Setup (imports, building the scene, opening the writer) is
left out: it is paid once per dataset. The reference floor is the expert and physics alone (no images).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import _common  # first: it sets the thread counts before numpy and torch load

from dexbev.sim.benchmark import BenchmarkEnv
from dexbev.sim.experts import ScriptedExpert
from dexbev.sim.generate import dataset_features, run_episode
from dexbev.sim.lerobot_writer import open_writer
from dexbev.sim.render_mesh import RENDER_MESHES

VARIANTS = {  # name: (render meshes, writer)
    "before: full meshes, lerobot's add_frame/save_episode": (None, "lerobot"),
    "full meshes, dexbev writer": (None, "dexbev"),
    "after: light meshes, dexbev writer": (RENDER_MESHES, "dexbev"),
}


def record(env, expert, writer, seeds, condition: str, images: bool = True) -> tuple[float, int]:
    """CPU seconds and frames for recording ``seeds`` (and writing them, when ``writer``)."""
    start, frames = time.process_time(), 0
    for seed in seeds:
        if images:
            result = run_episode(env, expert, seed, condition)
            frames += len(result["frames"])
            writer.save_episode(result["frames"])
        else:
            obs = env.reset(seed, condition, render=False)
            expert.reset(seed)
            success = False
            while env.steps < env.spec.horizon and not success:
                obs, success = env.step(expert.act(obs)[0], render=False)
                frames += 1
    return time.process_time() - start, frames


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="lift")
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--condition", default="camera+layout")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    _common.pin_one_core()
    warnings.filterwarnings("ignore", message="Converting input from bool to", category=RuntimeWarning)
    seeds = list(range(100, 100 + args.episodes))
    envs = {m: BenchmarkEnv(args.task, args.robot, render_meshes=m) for m in (None, RENDER_MESHES)}
    expert = ScriptedExpert(args.task, envs[None].arm_order)
    features = dataset_features(envs[None])
    fps = int(envs[None].spec.control_freq)
    per_frame: dict[str, list[float]] = {name: [] for name in VARIANTS}
    floor: list[float] = []
    n_frames = 0
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            for i, (name, (meshes, kind)) in enumerate(VARIANTS.items()):
                root = Path(tmp) / f"r{r}v{i}"
                writer = open_writer(kind, "bench/generate", root, fps, features, args.robot)
                cpu, n_frames = record(envs[meshes], expert, writer, seeds, args.condition)
                writer.finalize()
                shutil.rmtree(root)
                per_frame[name].append(1e3 * cpu / n_frames)
            cpu, n = record(envs[None], expert, None, seeds, args.condition, images=False)
            floor.append(1e3 * cpu / n)
    before = statistics.median(per_frame[next(iter(VARIANTS))])
    print(
        f"{args.task}/{args.robot}, {args.condition}, {args.episodes} episodes ({n_frames} frames), two 128² RGB-D "
        f"cameras; CPU ms per recorded frame, median of {args.repeats}; one core\n"
    )
    rows = [
        (name, f"{statistics.median(v):.1f}", f"{before / statistics.median(v):.2f}x") for name, v in per_frame.items()
    ]
    rows.append(("floor: expert + physics, no images, no writer", f"{statistics.median(floor):.1f}", ""))
    _common.print_table(["variant", "CPU ms per frame", "vs before"], rows)
    for env in envs.values():
        env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
