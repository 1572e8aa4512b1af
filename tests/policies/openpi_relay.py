"""Run by the robot side's own environment (.venv-client, deploy/client-requirements.lock), never by the project's:
an unchanged openpi-client `WebsocketClientPolicy` connected to `python -m dexbev.serve`, relaying each observation
read from stdin to the server and its reply to stdout (4-byte big-endian length, then openpi's msgpack)."""

import struct
import sys

from openpi_client import msgpack_numpy
from openpi_client.websocket_client_policy import WebsocketClientPolicy


def read():
    head = sys.stdin.buffer.read(4)
    if len(head) < 4:
        return None
    return msgpack_numpy.unpackb(sys.stdin.buffer.read(struct.unpack(">I", head)[0]))


def write(obj) -> None:
    data = msgpack_numpy.packb(obj)
    sys.stdout.buffer.write(struct.pack(">I", len(data)) + data)
    sys.stdout.buffer.flush()


policy = WebsocketClientPolicy(host="127.0.0.1", port=int(sys.argv[1]))
write({"metadata": policy.get_server_metadata()})
while (obs := read()) is not None:
    try:
        write({"reply": policy.infer(obs)})
    except RuntimeError as err:  # the server's text reply: openpi-client raises it
        write({"error": str(err)})
