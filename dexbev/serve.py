"""`python -m dexbev.serve <checkpoint> --robot panda --dataset sim_lift_panda_100 [--host 127.0.0.1 --port 8000]`:
a checkpoint behind openpi's WebSocket protocol, so an unchanged `openpi-client` (`WebsocketClientPolicy`) drives
it (docs/deploy.md).

The protocol, as openpi's server speaks it: on connect the server sends its metadata (msgpack); then each binary
message from the client is one observation (msgpack with numpy arrays) and gets one reply, the chunk. A request
that fails gets a text reply with the error, which `openpi-client` raises, and the connection goes on serving.
Each connection samples from a generator of its own, seeded with `--seed`: a client's chunks are those of
`dexbev.policies.load(...).act()` on the same observations with the same seed, whoever else is connected.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time

import numpy as np

from dexbev.config import NOISE_SCALE

log = logging.getLogger("dexbev.serve")


def _pack_default(obj):
    """numpy arrays and scalars as openpi's msgpack_numpy writes them."""
    if isinstance(obj, (np.ndarray, np.generic)) and obj.dtype.kind in ("V", "O", "c"):
        raise ValueError(f"unsupported dtype {obj.dtype}")
    if isinstance(obj, np.ndarray):
        return {b"__ndarray__": True, b"data": obj.tobytes(), b"dtype": obj.dtype.str, b"shape": obj.shape}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    return obj


def _unpack_hook(obj):
    if b"__ndarray__" in obj:
        return np.ndarray(buffer=obj[b"data"], dtype=np.dtype(obj[b"dtype"]), shape=obj[b"shape"])
    if b"__npgeneric__" in obj:
        return np.dtype(obj[b"dtype"]).type(obj[b"data"])
    return obj


def packb(obj) -> bytes:
    import msgpack

    return msgpack.packb(obj, default=_pack_default)


def unpackb(data: bytes):
    import msgpack

    return msgpack.unpackb(data, object_hook=_unpack_hook)


def handle(policy, seed: int):
    """The per-connection handler: metadata, then one reply per observation. Connections are served at once, their
    inferences one at a time: the shared weights in two threads at once gave chunks 1e-3 off those of `act()`."""
    import threading

    lock = threading.Lock()

    def handler(ws) -> None:
        from websockets.exceptions import ConnectionClosed

        client, requests = _peer(ws), 0
        log.info("client %s connected", client)
        session = policy.fork(seed)
        try:
            ws.send(packb(policy.metadata))
            for message in ws:
                requests += 1
                _reply(ws, session, lock, message)
        except ConnectionClosed as closed:  # a client that just goes away (openpi's does) is the normal end
            log.info("client %s disconnected after %d requests (%s)", client, requests, _close_reason(closed))
            return
        log.info("client %s disconnected after %d requests", client, requests)

    return handler


def _reply(ws, session, lock, message) -> None:
    """One observation -> one reply: the chunk, or the error as a text message (the connection goes on)."""
    start = time.perf_counter()
    try:
        if isinstance(message, str):
            raise ValueError("an observation is a binary msgpack message, not text")
        observation = unpackb(message)
        with lock:
            out = session.act(observation)
        out["server_timing"] = {"infer_ms": 1000 * (time.perf_counter() - start)}
    except Exception as err:  # the client gets the error; this connection and the others go on
        log.warning("request refused: %s: %s", type(err).__name__, err)
        ws.send(f"{type(err).__name__}: {err}")
        return
    ws.send(packb(out))


def _peer(ws) -> str:
    address = getattr(ws, "remote_address", None)
    return f"{address[0]}:{address[1]}" if isinstance(address, tuple) and len(address) >= 2 else str(address)


def _close_reason(closed) -> str:
    frame = closed.rcvd or closed.sent
    return f"close code {frame.code}" if frame is not None else "no close frame"


def serve(policy, host: str = "127.0.0.1", port: int = 8000, seed: int = 0, ready=None) -> None:
    """Serve ``policy`` (a ``DeployedPolicy``) until interrupted; ``ready(server)`` is called once listening."""
    from websockets.sync.server import serve as ws_serve

    with ws_serve(handle(policy, seed), host, port, compression=None, max_size=None) as server:
        log.info("serving %s on ws://%s:%d", policy.checkpoint, host, server.socket.getsockname()[1])
        if ready is not None:
            ready(server)
        server.serve_forever()


def bev_frame_of(dataset: str, checkpoint) -> np.ndarray | None:
    """``T_world_bev`` for running ``checkpoint`` in dataset ``dataset``'s configured BEV frame, as the checkpoint
    was trained (``dexbev.policies.frames.trained_bev``): the RoI's bottom centre for ``roi_bottom_center``; None for
    a frame that follows the table, which the policy places on the table each observation shows."""
    from dexbev.align.frames import roi_frame
    from dexbev.align.stage import configured_bev_frame
    from dexbev.data.checks import load_dataset_config
    from dexbev.policies.checkpoint import read_checkpoint
    from dexbev.policies.frames import trained_bev

    frame = configured_bev_frame(load_dataset_config(dataset))
    if frame is None:
        raise ValueError(
            f"dataset {dataset!r} suggests its BEV RoI from its demos (no fixed frame); pass --T-world-bev"
        )
    frame = trained_bev(read_checkpoint(checkpoint), frame)
    if frame["frame"] == "table":
        return None
    if frame["frame"] != "roi_bottom_center":
        raise ValueError(f"{checkpoint} reads a BEV frame on the robot's base ({frame['frame']}); pass --T-world-bev")
    return roi_frame(frame["roi"])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dexbev.serve", description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--robot", required=True, help="the robot it runs on (a conf/robot/ name)")
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--dataset",
        help="the deployment's BEV frame from this dataset's config, in the frame the checkpoint was trained in (one "
        "that follows the table is placed on the table each observation shows)",
    )
    where.add_argument("--T-world-bev", help="the BEV frame: 16 comma-separated numbers, row-major (or per request)")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=8000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise-scale", type=float, default=NOISE_SCALE, help="the flow's starting noise (conf/eval)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    logging.getLogger("websockets").setLevel(logging.WARNING)  # its open/close lines: ours say who and how many
    from dexbev.policies import load

    if args.dataset:
        T_world_bev = bev_frame_of(args.dataset, args.checkpoint)
    else:
        T_world_bev = np.array([float(x) for x in args.T_world_bev.split(",")]).reshape(4, 4)
    policy = load(args.checkpoint, args.robot, T_world_bev=T_world_bev, seed=args.seed, noise_scale=args.noise_scale)
    signal.signal(signal.SIGTERM, _stop)  # `kill <pid>` stops it like Ctrl-C: the socket closed, one line logged
    try:
        serve(policy, args.host, args.port, args.seed)
    except KeyboardInterrupt:
        log.info("stopped")
    return 0


def _stop(signum, frame):
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
