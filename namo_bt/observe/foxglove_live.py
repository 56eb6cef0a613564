"""``namo-mission --foxglove PORT``: the bag's channels live, over the Foxglove WebSocket
protocol (``foxglove.websocket.v1``), served by the ``foxglove-sdk`` package. The SDK's server
takes the protocol under its newer name, subprotocol ``foxglove.sdk.v1`` (the same messages;
Foxglove and other current clients offer both names).

Every topic of :data:`namo_bt.observe.rosmsg.TOPICS` (and with ``images`` the camera's,
:data:`~namo_bt.observe.rosmsg.IMAGE_TOPIC`) is advertised as a channel with message
encoding ``cdr`` and its ``ros2msg`` schema, the same bytes as in ``mission.mcap``, stamped on
the robot clock [ns]. Foxglove (or any client of the protocol) subscribes to what it shows; a
channel nobody subscribed to costs a flag test (:meth:`LiveServer.wants`), so with no client
the mission pays nothing but the bag it records anyway. The latched topics (``/map``,
``/tf_static``) are sent again to each new subscriber, as a ROS 2 transient-local publisher
does. The server binds 127.0.0.1 unless told another address; it has its own SDK context, so
nothing else of the process is served.
"""

from __future__ import annotations

import threading

from namo_bt.observe.rosmsg import message_definition, topics

SERVER_NAME = "namo-mission"


class LiveServer:
    """The Foxglove WebSocket server of one mission.

    Args:
        port: TCP port (0: any free one, see :attr:`port`)
        host: the address to bind (127.0.0.1: this host only)
        images: advertise the camera image's channel too (``--record-images``)

    Raises:
        OSError: the port cannot be bound
        RuntimeError: ``foxglove-sdk`` is not installed
    """

    def __init__(self, port: int, host: str = "127.0.0.1", images: bool = False):
        try:
            import foxglove
        except ImportError:
            raise RuntimeError("--foxglove needs foxglove-sdk: pip install foxglove-sdk") from None
        self._context = foxglove.Context()
        self._channels = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        self._resend: set[str] = set()
        self._fresh: set[str] = set()  # topics a client subscribed to since last asked
        self._lock = threading.Lock()
        for t in topics(images):
            schema = foxglove.Schema(name=t.type, encoding="ros2msg", data=message_definition(t.type).encode())
            self._channels[t.name] = foxglove.Channel(t.name, schema=schema, message_encoding="cdr",
                                                      context=self._context)
        server = self

        class Listener:
            """Marks a latched topic for sending again when a client subscribes to it."""

            def on_subscribe(self, client, channel) -> None:
                with server._lock:
                    server._fresh.add(channel.topic)
                    if channel.topic in ("/map", "/tf_static"):
                        server._resend.add(channel.topic)

        try:
            self._server = foxglove.start_server(name=SERVER_NAME, host=host, port=port,
                                                 context=self._context,
                                                 server_listener=Listener())  # type: ignore[arg-type]
        except RuntimeError as exc:  # the SDK reports a port in use as a RuntimeError
            raise OSError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        self.host = host
        self.port = int(self._server.port)

    def wants(self, topic: str) -> bool:
        """Whether a client is subscribed to ``topic`` now."""
        self._send_latched()
        return self._channels[topic].has_sinks()

    def fresh(self, topic: str) -> bool:
        """Whether a client subscribed to ``topic`` since the last call (the recorder then
        sends what it would otherwise skip as unchanged, e.g. the MOs)."""
        with self._lock:
            if topic not in self._fresh:
                return False
            self._fresh.discard(topic)
            return True

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """One CDR message on ``topic`` at ``log_time_ns`` [ns, robot clock]."""
        self._channels[topic].log(data, log_time=log_time_ns)

    def latch(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """A latched topic's message: kept for the clients that subscribe later, sent now."""
        with self._lock:
            self._latched[topic] = (log_time_ns, data)
        self.write(topic, log_time_ns, data)

    def _send_latched(self) -> None:
        with self._lock:
            if not self._resend:
                return
            topics, self._resend = self._resend, set()
            pending = [(t, self._latched[t]) for t in topics if t in self._latched]
        for topic, (ns, data) in pending:
            self.write(topic, ns, data)

    def close(self) -> None:
        """Stop serving (clients are disconnected); again: nothing."""
        with self._lock:
            server, self._server = self._server, None  # type: ignore[assignment]
        if server is not None:
            server.stop()
