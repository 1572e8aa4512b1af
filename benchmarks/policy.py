"""Policy cost on the CPU, per model config, printed as a table (median of repeats).

    .venv/bin/python benchmarks/policy.py [--repeats 5] [--batch 32] [--storage outputs/bench]

* training samples/s: forward + backward + AdamW step on batches from the BEV cache, with 1 and with 2
  torch threads (the ratio says how much a second core buys);
* inference latency per chunk: ``dexbev.evaluation.runner.PolicyChunks`` on a live benchmark observation (Lift,
  2 cameras at 128²), which includes the BEV build from the raw RGB-D, the views' preparation and the
  10-step flow sampling; the reference row is the BEV build alone.
* LeRobot's ACT and Diffusion Policy (``conf/model/lerobot_*.yaml``): their training step as
  ``dexbev.policies.lerobot.training`` takes it (LeRobot's pre-processor, ``forward``, the preset optimiser) on batches
  of LeRobot's default size 8 from their LeRobot export, and one chunk predicted by ``select_action`` on an empty
  queue (pre- and post-processing included; the image resize is the evaluation loop's, ``benchmarks/eval.py``).

* a request to ``python -m dexbev.serve`` (the committed ``result_dexbev`` checkpoint, a live Lift observation,
  one thread): over a local WebSocket in openpi's msgpack format (serialisation both ways, the BEV, the model),
  against in-process ``act()`` on the same observation and the serialisation alone.

It builds (once, then reuses) ``sim_lift_panda`` with 2 demos through the real stages.
"""

from __future__ import annotations

import argparse
import statistics
import time

import _common  # first: it sets the thread counts before numpy and torch load
import torch

from dexbev.config import load_experiment_config
from dexbev.data.cache import load_cache_index
from dexbev.data.loader import BevCacheDataset, make_dataloader
from dexbev.data.store import EpisodeStore
from dexbev.paths import DatasetPaths
from dexbev.pipeline import run
from dexbev.policies.flow import FlowPolicy
from dexbev.policies.flow.cache_inputs import policy_config, training_fields

MODELS = ("small", "state", "dexbev", "dexbev_bev", "ablation_2d")


def model_for(name: str, cache) -> FlowPolicy:
    exp = load_experiment_config("demo", [f"model={name}"])
    return FlowPolicy(policy_config(exp, [load_cache_index(cache)]))


def train_rate(model: FlowPolicy, cache, batch_size: int, repeats: int, threads: int) -> float:
    torch.set_num_threads(threads)
    fields, vertex, embodiment = training_fields(model)
    ds = BevCacheDataset(cache, fields=fields, bev_vertex=vertex, embodiment=embodiment)
    batches = [b for b, _ in zip(make_dataloader(ds, batch_size=batch_size, num_workers=0, seed=0), range(repeats + 1))]
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-4)
    times = []
    for i, batch in enumerate(batches):
        start = time.perf_counter()
        loss = model.loss(batch)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        if i:  # the first step warms up allocators
            times.append(time.perf_counter() - start)
    return batch_size / statistics.median(times)


def baseline_rate(kind: str, storage: str, repeats: int, threads: int) -> float:
    torch.set_num_threads(threads)
    _, _, dataset, config, policy, pre, _ = _common.lerobot_baseline(kind, storage)
    generator = torch.Generator().manual_seed(0)
    loader = torch.utils.data.DataLoader(dataset, batch_size=8, shuffle=True, generator=generator)
    batches = [pre(b) for b, _ in zip(loader, range(repeats + 1))]
    optimiser = config.get_optimizer_preset().build(policy.get_optim_params())
    policy.train()
    times = []
    for i, batch in enumerate(batches):
        start = time.perf_counter()
        loss, _ = policy.forward(batch)
        loss.backward()
        optimiser.step()
        optimiser.zero_grad()
        if i:
            times.append(time.perf_counter() - start)
    return 8 / statistics.median(times)


def baseline_row(kind: str, storage: str, repeats: int) -> tuple:
    """(name, parameters, train samples/s at 1 and 2 threads, ms per predicted chunk) of a LeRobot baseline."""
    one, two = baseline_rate(kind, storage, repeats, 1), baseline_rate(kind, storage, repeats, 2)
    torch.set_num_threads(1)
    _, _, dataset, config, policy, pre, post = _common.lerobot_baseline(kind, storage)
    n_obs = int(getattr(config, "n_obs_steps", 1))  # Diffusion Policy's items hold its 2 observation steps
    item = dataset[0]
    frame = {k: v[-1] if n_obs > 1 else v for k, v in item.items() if k.startswith("observation.")}
    policy.eval()
    latency = []
    with torch.no_grad():
        for _ in range(repeats):
            policy.reset()
            start = time.perf_counter()
            post(policy.select_action(pre(dict(frame))))
            latency.append(1000 * (time.perf_counter() - start))
    params = sum(p.numel() for p in policy.parameters())
    return (f"lerobot_{kind}", params, one, two, statistics.median(latency))


def serve_rows(obs: dict, robot, repeats: int) -> list[tuple]:
    """(what, ms) of a served request against in-process ``act()`` and the serialisation alone."""
    import threading
    from pathlib import Path

    from websockets.sync.client import connect

    from dexbev.policies import load
    from dexbev.serve import bev_frame_of, packb, serve, unpackb
    from dexbev.sim.benchmark import deploy_observation

    checkpoint = Path(__file__).resolve().parents[1] / "checkpoints" / "result_dexbev" / "checkpoint.pt"
    policy = load(checkpoint, robot.name, T_world_bev=bev_frame_of("sim_lift_panda_100", checkpoint))
    raw = deploy_observation(obs, robot)
    act_ms, wire_ms, pack_ms = [], [], []
    for _ in range(repeats):
        start = time.perf_counter()
        policy.act(raw)
        act_ms.append(1000 * (time.perf_counter() - start))
        start = time.perf_counter()
        unpackb(packb(raw))
        pack_ms.append(1000 * (time.perf_counter() - start))
    up = threading.Event()
    holder = {}
    thread = threading.Thread(
        target=serve, args=(policy, "127.0.0.1", 0, 0, lambda srv: (holder.update(srv=srv), up.set())), daemon=True
    )
    thread.start()
    up.wait(60)
    port = holder["srv"].socket.getsockname()[1]
    with connect(f"ws://127.0.0.1:{port}", max_size=None, compression=None) as ws:
        unpackb(ws.recv())
        for _ in range(repeats + 1):
            start = time.perf_counter()
            ws.send(packb(raw))
            unpackb(ws.recv())
            wire_ms.append(1000 * (time.perf_counter() - start))
    holder["srv"].shutdown()
    med = statistics.median
    return [
        ("`act()` in process (BEV + views + model)", med(act_ms)),
        ("request through `dexbev.serve` (msgpack both ways + the same)", med(wire_ms[1:])),
        ("msgpack pack + unpack of the observation alone", med(pack_ms)),
    ]


def main(argv=None) -> int:
    from dexbev.geometry import CameraView, bev_from_views, invert_transform
    from dexbev.policies.flow.observation import PolicyChunks
    from dexbev.policies.frames import bev_frame
    from dexbev.sim.benchmark import BenchmarkEnv

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--storage", default="outputs/bench")
    parser.add_argument("--serve-only", action="store_true", help="only the served request's table")
    args = parser.parse_args(argv)
    run("sim_lift_panda", args.storage, ["source.n_episodes=2"], stages=("raw", "aligned", "cache"), progress=False)
    paths = DatasetPaths(args.storage, "sim_lift_panda")
    index = load_cache_index(paths.cache)
    bev = dict(EpisodeStore(paths.aligned).info.bev)
    rows = []
    with BenchmarkEnv("lift", "panda") as env:
        obs = env.reset(1000, "camera+layout", render=True)
        T_world_bev = bev_frame(bev)(obs)
        torch.set_num_threads(1)
        grid_chunks = PolicyChunks(model_for("small", paths.cache).eval(), index["tasks"], index["grid"], env.robot)
        bev_ms = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            T_bev_world = invert_transform(T_world_bev)
            views = [
                CameraView(obs["images"][c], obs["depth"][c], obs["K"][c], T_bev_world @ obs["T_world_cam"][c], c)
                for c in obs["images"]
            ]
            bev_from_views(views, grid_chunks.grid)
            bev_ms.append(1000 * (time.perf_counter() - start))
        for name in () if args.serve_only else MODELS:
            model = model_for(name, paths.cache)
            params = sum(p.numel() for p in model.parameters())
            one = train_rate(model, paths.cache, args.batch, args.repeats, 1)
            two = train_rate(model_for(name, paths.cache), paths.cache, args.batch, args.repeats, 2)
            torch.set_num_threads(1)
            chunks = PolicyChunks(model.eval(), index["tasks"], index["grid"], env.robot, index.get("objects", []))
            latency = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                chunks(obs, T_world_bev)
                latency.append(1000 * (time.perf_counter() - start))
            rows.append((name, params, one, two, statistics.median(latency)))
        served = serve_rows(obs, env.robot, args.repeats)
    for kind in () if args.serve_only else ("act", "diffusion"):
        rows.append(baseline_row(kind, args.storage, args.repeats))
    print(f"one CPU core (two for the second column), batch {args.batch} (LeRobot's: 8), median of {args.repeats}\n")
    table = [
        (f"`{n}`", f"{p / 1e6:.2f} M", f"{one:.0f}", f"{two:.0f}", f"{two / one:.2f}", f"{ms:.1f}")
        for n, p, one, two, ms in rows
    ]
    table.append(("BEV build alone (2 views, 224²)", "", "", "", "", f"{statistics.median(bev_ms):.1f}"))
    _common.print_table(
        ["model", "parameters", "train samples/s, 1 thread", "2 threads", "ratio", "inference ms / chunk (1 thread)"],
        table,
    )
    print(f"\n`result_dexbev` served (1 thread, Lift observation of 2 cameras at 128², median of {args.repeats})\n")
    _common.print_table(["request", "ms"], [(what, f"{ms:.1f}") for what, ms in served])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
