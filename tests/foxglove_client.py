"""A client of the Foxglove WebSocket protocol (subprotocol ``foxglove.websocket.v1``), written
from its specification (foxglove/ws-protocol, docs/spec.md) for the tests, with the
``websockets`` package; it shares no code with ``foxglove-sdk``, the server it tests.

What it does: connect offering the subprotocol (and ``foxglove.sdk.v1``, the name the SDK's
server now takes for the same protocol); take the server's JSON ``serverInfo`` and
``advertise`` messages (channels: id, topic, encoding, schemaName, schema, schemaEncoding);
send ``subscribe`` with ids it chooses; take binary Message Data (opcode 0x01, uint32 LE
subscription id, uint64 LE receive timestamp [ns], the payload) and decode each payload with
``mcap-ros2-support``'s CDR decoder from the advertised ``ros2msg`` schema.
"""

from __future__ import annotations

import json
import struct
import time
from dataclasses import dataclass, field

# the spec's name, and the name foxglove-sdk (and foxglove_bridge 3) accept: the same protocol
# under a new name (foxglove-sdk answers only the second); a client offers both, as Foxglove does
SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
MESSAGE_DATA = 0x01
_HEAD = struct.Struct("<BIQ")  # opcode, subscription id, timestamp [ns]


@dataclass
class Received:
    """What the client received: the server's info, its channels by id, the decoded messages."""

    subprotocol: str = ""
    server_info: dict | None = None
    channels: dict[int, dict] = field(default_factory=dict)
    messages: list[tuple[str, int, object]] = field(default_factory=list)  # (topic, stamp [ns], msg)


def watch(url: str, topics: set[str], until, timeout: float) -> Received:
    """Connect to ``url``, subscribe to ``topics`` once advertised, decode what comes until
    ``until(received)`` holds or ``timeout`` [s] passed (then returns what it has)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    got = Received()
    decoders: dict[int, object] = {}
    subscribed: dict[int, int] = {}  # subscription id -> channel id
    factory = DecoderFactory()
    deadline = time.monotonic() + timeout
    with connect(url, subprotocols=list(SUBPROTOCOLS), open_timeout=timeout) as ws:  # type: ignore[arg-type]
        assert ws.subprotocol in SUBPROTOCOLS, ws.subprotocol
        got.subprotocol = str(ws.subprotocol)
        while time.monotonic() < deadline and not until(got):
            try:
                frame = ws.recv(timeout=max(0.01, min(0.5, deadline - time.monotonic())))
            except TimeoutError:
                continue
            except ConnectionClosed:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    got.server_info = msg
                elif msg["op"] == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        got.channels[ch["id"]] = ch
                        if ch["topic"] in topics and ch["id"] not in subscribed.values():
                            sub_id = len(subscribed) + 1
                            subscribed[sub_id] = ch["id"]
                            subs.append({"id": sub_id, "channelId": ch["id"]})
                            schema = Schema(id=ch["id"], name=ch["schemaName"], encoding=ch["schemaEncoding"],
                                            data=ch["schema"].encode())
                            decoders[ch["id"]] = factory.decoder_for(ch["encoding"], schema)
                    if subs:
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            opcode, sub_id, stamp = _HEAD.unpack_from(frame)
            if opcode != MESSAGE_DATA or sub_id not in subscribed:
                continue
            channel = subscribed[sub_id]
            decode = decoders[channel]
            got.messages.append((got.channels[channel]["topic"], stamp,
                                 decode(bytes(frame[_HEAD.size:]))))  # type: ignore[operator]
    return got
