"""The committed ``result_dexbev``'s chunks through this checkout's inference path against an older commit's.

    .venv/bin/python benchmarks/chunk_agreement.py [--against 6cd7f18] [--seeds 1000-1004]

Each commit, in its own process, loads the checkpoint with ``dexbev.policies.load`` and acts once on the first
observation of each seed under ``official`` and ``camera+layout`` (Lift, the Panda and the UR5e, the noise reset to
the seed), as the evaluation does; the table gives the largest difference between the two commits' chunks.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from training import HERE, deployed_policy, old_and_new, run_in_tree

CONDITIONS = ("official", "camera+layout")


def dump(out: str, seeds: range) -> None:
    import torch

    torch.set_num_threads(1)
    from dexbev.serve import bev_frame_of
    from dexbev.sim.benchmark import BenchmarkEnv, deploy_observation

    chunks = {}
    for robot in ("panda", "ur5e"):
        with BenchmarkEnv("lift", robot) as env:
            checkpoint = HERE / "checkpoints" / "result_dexbev" / "checkpoint.pt"
            policy = deployed_policy(checkpoint, env.robot.name, bev_frame_of(f"sim_lift_{robot}_100", checkpoint))
            for seed in seeds:
                for condition in CONDITIONS:
                    obs = env.reset(seed, condition, render=True)
                    policy.reset(seed)
                    chunks[f"{robot}/{seed}/{condition}"] = policy.act(deploy_observation(obs, env.robot))["actions"]
    np.savez(out, **chunks)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", default="6cd7f18")
    parser.add_argument("--seeds", default="1000-1004")
    parser.add_argument("--dump", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    first, last = (int(s) for s in args.seeds.split("-"))
    seeds = range(first, last + 1)
    if args.dump:
        dump(args.dump, seeds)
        return 0
    with tempfile.TemporaryDirectory(prefix="dexbev-chunks-") as tmp, old_and_new(args.against, Path(tmp)) as trees:
        for name, tree in trees.items():
            run_in_tree(name, tree, [__file__, "--dump", f"{tmp}/{name}.npz", "--seeds", args.seeds])
        old, new = np.load(f"{tmp}/old.npz"), np.load(f"{tmp}/new.npz")
        diff = {k: np.abs(old[k] - new[k]) for k in old.files}
    position = max(float(d[:, :3].max()) for d in diff.values())
    print(
        f"{len(diff)} chunks ({args.against} against this checkout): the largest difference of a position "
        f"{position:.2e} m, of any entry {max(float(d.max()) for d in diff.values()):.2e}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
