"""`python -m dexbev.serve` driven by an unchanged openpi-client 0.1.2 in the robot side's own environment
(.venv-client: numpy < 2): a sim episode through the server gets the chunks of in-process `act()` with the same
seed; a malformed request gets an error reply and the server goes on; two clients at once each get their own."""

import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dexbev.serve import packb, unpackb
from dexbev.sim.benchmark import deploy_observation

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINT = ROOT / "checkpoints" / "result_dexbev" / "checkpoint.pt"
CLIENT = ROOT / ".venv-client" / "bin" / "python"
SEED = 7
pytestmark = pytest.mark.skipif(not CLIENT.exists(), reason="no .venv-client: run scripts/bootstrap.sh")


class Relay:
    """openpi-client in its own environment, fed observations through a pipe."""

    def __init__(self, port: int):
        self.proc = subprocess.Popen(
            [str(CLIENT), str(Path(__file__).with_name("openpi_relay.py")), str(port)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"},
        )
        self.metadata = self._read()["metadata"]

    def _read(self):
        head = self.proc.stdout.read(4)
        assert len(head) == 4, "the client exited"
        return unpackb(self.proc.stdout.read(struct.unpack(">I", head)[0]))

    def infer(self, obs: dict) -> dict:
        data = packb(obs)
        self.proc.stdin.write(struct.pack(">I", len(data)) + data)
        self.proc.stdin.flush()
        return self._read()

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


#: The module's server process, for the last test, which stops it.
SERVER = {}


@pytest.fixture(scope="module")
def server_log(tmp_path_factory):
    return tmp_path_factory.mktemp("serve") / "server.log"


@pytest.fixture(scope="module")
def server(server_log):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dexbev.serve",
            str(CHECKPOINT),
            "--robot",
            "panda",
            "--dataset",
            "sim_lift_panda_100",
            "--port",
            str(port),
            "--seed",
            str(SEED),
        ],
        cwd=ROOT,
        stderr=open(server_log, "wb"),
    )
    deadline = time.time() + 120
    while "serving" not in server_log.read_text():  # a probe connection would log a client of its own
        assert proc.poll() is None and time.time() < deadline, server_log.read_text()[-3000:]
        time.sleep(0.5)
    SERVER["proc"] = proc
    yield port
    proc.terminate()
    proc.wait(timeout=30)


def _drive(relay: Relay, condition: str, seed: int, steps: int = 24):
    """A sim episode's first ``steps`` control steps with the server's chunks through the benchmark's tracker;
    returns the observations sent and the replies."""
    from dexbev.align.stage import configured_bev_frame
    from dexbev.data.checks import load_dataset_config
    from dexbev.policies.checkpoint import read_checkpoint
    from dexbev.policies.control import ChunkController, ChunkTracker
    from dexbev.policies.frames import bev_frame, trained_bev
    from dexbev.sim.benchmark import BenchmarkEnv

    sent, replies = [], []
    # The benchmark's frame for the checkpoint: fixed, or placed on the table each observation shows, as the server
    # places it from the same depth.
    T_world_bev_of = bev_frame(
        trained_bev(read_checkpoint(CHECKPOINT), configured_bev_frame(load_dataset_config("sim_lift_panda_100")))
    )
    with BenchmarkEnv("lift", "panda") as env:

        def plan(obs, _):
            raw = deploy_observation(obs, env.robot)
            reply = relay.infer(raw)
            assert "reply" in reply, reply
            sent.append(raw)
            replies.append(reply["reply"])
            return reply["reply"]["actions"]

        tracker = ChunkTracker(chunk_spacing=relay.metadata["chunk_spacing"], rate=0.1, lag_m=0.01, grip_margin=0.1)
        controller = ChunkController(env.robot, env.arm_order, T_world_bev_of, tracker, 8, plan=plan)
        controller.reset(seed)
        obs = env.reset(seed, condition)
        while env.steps < steps:
            for action in np.atleast_2d(controller.act(obs)):
                obs, _ = env.step(action)
    return sent, replies


def _in_process(sent):
    from dexbev.policies import load
    from dexbev.serve import bev_frame_of

    policy = load(CHECKPOINT, "panda", T_world_bev=bev_frame_of("sim_lift_panda_100", CHECKPOINT), seed=SEED)
    return [policy.act(obs) for obs in sent]


def test_a_sim_episode_through_openpi_client_gets_the_in_process_chunks(server):
    relay = Relay(server)
    assert relay.metadata["robot"] == "panda" and relay.metadata["tasks"] == ["lift the red cube"]
    sent, replies = _drive(relay, "camera+layout", 1000)
    relay.close()
    assert len(replies) >= 3  # replanned as the episode went on
    for reply, expected in zip(replies, _in_process(sent), strict=True):
        np.testing.assert_allclose(reply["actions"], expected["actions"], atol=1e-5)
        np.testing.assert_allclose(reply["tcp_poses"], expected["tcp_poses"], atol=1e-5)
        assert reply["server_timing"]["infer_ms"] > 0


def test_a_malformed_request_gets_an_error_and_the_server_goes_on(server):
    from websockets.sync.client import connect

    from dexbev.sim.benchmark import BenchmarkEnv

    relay = Relay(server)
    with BenchmarkEnv("lift", "panda") as env:
        good = deploy_observation(env.reset(1000, "official"), env.robot)
    bad = {k: v for k, v in good.items() if k != "images"}
    error = relay.infer(bad)
    assert "camera 'robot0_eye_in_hand': missing images" in error["error"]
    assert "reply" in relay.infer(good)  # the same connection still serves
    with connect(f"ws://127.0.0.1:{server}", max_size=None) as ws:  # not even msgpack
        unpackb(ws.recv())
        ws.send(b"\xc1 not msgpack")
        assert isinstance(ws.recv(), str)
        ws.send(packb(good))
        assert "actions" in unpackb(ws.recv())
    relay.close()


def test_two_clients_at_once_each_get_their_own_chunks(server):
    """Two openpi clients send their own observations at the same time (threads; the scenes are rendered first,
    in this thread): each gets the chunks that its own sequence gives in process."""
    import threading

    from dexbev.sim.benchmark import BenchmarkEnv

    with BenchmarkEnv("lift", "panda") as env:
        sequences = [
            [deploy_observation(env.reset(seed, condition), env.robot) for seed in seeds]
            for condition, seeds in (("official", (1001, 1002, 1003)), ("camera", (1004, 1005, 1006)))
        ]
    relays = [Relay(server), Relay(server)]
    replies = {}

    def run(i):
        replies[i] = [relays[i].infer(obs)["reply"] for obs in sequences[i]]

    threads = [threading.Thread(target=run, args=(i,)) for i in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=600)
    for relay in relays:
        relay.close()
    for i in (0, 1):
        for reply, expected in zip(replies[i], _in_process(sequences[i]), strict=True):
            np.testing.assert_allclose(reply["actions"], expected["actions"], atol=1e-5)


def test_a_client_going_away_is_one_info_line_and_sigterm_stops_the_server(server, server_log):
    """openpi's client closes without a close frame; that is a normal end: one INFO line, no ERROR, no traceback.
    Then `kill <pid>` (SIGTERM) stops the server with a line of its own (docs/deploy.md)."""
    from websockets.sync.client import connect

    start = len(server_log.read_text())
    relay = Relay(server)
    relay.close()  # the relay's process exits: its socket goes without a close frame
    with connect(f"ws://127.0.0.1:{server}", max_size=None) as ws:  # and a client that says goodbye
        unpackb(ws.recv())
    deadline = time.time() + 30
    while server_log.read_text()[start:].count("disconnected") < 2 and time.time() < deadline:
        time.sleep(0.2)
    new = server_log.read_text()[start:]
    assert "ERROR" not in new and "Traceback" not in new, new
    lines = [line for line in new.splitlines() if "disconnected" in line]
    assert len(lines) == 2 and all(" INFO client 127.0.0.1:" in line for line in lines), new
    assert "after 0 requests (no close frame)" in lines[0] or "after 0 requests (no close frame)" in lines[1], new
    proc = SERVER["proc"]
    proc.send_signal(signal.SIGTERM)  # `kill <pid>`
    assert proc.wait(timeout=30) == 0
    assert server_log.read_text().rstrip().endswith("dexbev.serve INFO stopped"), server_log.read_text()[-2000:]
