"""Network faults on loopback, for the tests that ride through them (issue 29): a Zenoh router
that can be killed and started again on the same port at once, and a TCP proxy that cuts and
restores a link and delays it.

Both are real: the router is ``python -m namo_bt.transport.router``'s own ``main`` in a process
of its own, the proxy carries the real Zenoh sessions' bytes over real sockets.
"""

from __future__ import annotations

import asyncio
import os
import random
import signal
import subprocess
import sys
import threading
from pathlib import Path

import yaml

from peers import wait_ready

#: a router whose interpreter has imported Zenoh and waits for a line on stdin before it opens
#: its session: a restart then takes milliseconds, not the interpreter's start-up (0.7 s idle,
#: seconds on a loaded machine), so that an outage lasts what the test says
_ROUTER_ON_CUE = ("import sys; import zenoh; from namo_bt.transport import router; "
                  "sys.stdin.readline(); sys.exit(router.main(sys.argv[1:]))")


class Router:
    """``python -m namo_bt.transport.router`` on ``endpoint``, started on cue.

    Args:
        endpoint: where it listens (``tcp/127.0.0.1:PORT``)
    """

    def __init__(self, endpoint: str):
        self.endpoint = endpoint
        self.proc: subprocess.Popen | None = None
        self._next = self._spawn()

    def _spawn(self) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-c", _ROUTER_ON_CUE, "--listen", self.endpoint],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)

    def start(self, timeout: float = 60.0) -> None:
        """Open the waiting router (bounded wait for its ready line); the next one waits behind it."""
        proc, self._next = self._next, None
        assert proc is not None and proc.stdin is not None
        proc.stdin.write("\n")
        proc.stdin.flush()
        wait_ready(proc, "namo-router ready", timeout)
        self.proc = proc
        self._next = self._spawn()

    def kill(self) -> None:
        """``kill -9`` of the running router (its sockets close, as a crashed router's do)."""
        assert self.proc is not None
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(10)
        self.proc = None

    def close(self) -> None:
        """End the running router and the one waiting (bounded waits)."""
        for proc in (self.proc, self._next):
            if proc is not None and proc.poll() is None:
                proc.kill()
                proc.wait(10)
        self.proc = self._next = None


class LinkProxy:
    """A TCP proxy on 127.0.0.1 between an executive and a robot process.

    Every chunk is delayed by ``latency`` plus a uniform jitter of at most ``jitter`` (in order,
    as TCP keeps it). :meth:`cut` holds every byte, both ways, as a cut network does (TCP keeps
    them, Zenoh's lease runs out, and connections opened meanwhile wait); :meth:`restore` lets
    them go on. It runs an asyncio loop on a thread of its own.

    Args:
        upstream_port: the robot process's port on 127.0.0.1
        latency: one-way delay [s]
        jitter: at most this much more or less [s] (uniform)
        seed: the jitter's random seed
    """

    def __init__(self, upstream_port: int, latency: float = 0.0, jitter: float = 0.0, seed: int = 0):
        self.upstream_port, self.latency, self.jitter = upstream_port, latency, jitter
        self._rng = random.Random(seed)
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._open: asyncio.Event | None = None
        self._server: asyncio.base_events.Server | None = None
        self.port = 0
        self.connections = 0
        self._thread = threading.Thread(target=self._run, name="link-proxy", daemon=True)
        self._thread.start()
        if not self._ready.wait(10):
            raise RuntimeError("the proxy did not start")

    @property
    def endpoint(self) -> str:
        """Where the executive connects (``tcp/127.0.0.1:PORT``)."""
        return f"tcp/127.0.0.1:{self.port}"

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.run_until_complete(self._serve())
        self._ready.set()
        self._loop.run_forever()

    async def _serve(self) -> None:
        self._open = asyncio.Event()
        self._open.set()
        self._server = await asyncio.start_server(self._client, "127.0.0.1", 0)
        self.port = self._server.sockets[0].getsockname()[1]

    def cut(self) -> None:
        """From now on hold every byte (the link is cut)."""
        assert self._open is not None
        self._loop.call_soon_threadsafe(self._open.clear)

    def restore(self) -> None:
        """Let the bytes held, and the next ones, go (the link is back)."""
        assert self._open is not None
        self._loop.call_soon_threadsafe(self._open.set)

    def close(self) -> None:
        """Stop serving and end the loop's thread (bounded wait)."""
        async def stop() -> None:
            if self._server is not None:
                self._server.close()
        asyncio.run_coroutine_threadsafe(stop(), self._loop).result(5)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        assert self._open is not None
        self.connections += 1
        try:
            await self._open.wait()  # a connection opened during a cut gets through once it is restored
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.upstream_port)
        except OSError:
            writer.close()
            return
        await asyncio.gather(self._pipe(reader, up_writer), self._pipe(up_reader, writer))

    async def _pipe(self, src: asyncio.StreamReader, dst: asyncio.StreamWriter) -> None:
        """Copy ``src`` to ``dst`` with the delay, holding everything while the link is cut."""
        assert self._open is not None
        loop = asyncio.get_running_loop()
        chunks: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()
        last_due = 0.0

        async def read() -> None:
            nonlocal last_due
            while True:
                try:
                    data = await src.read(65536)
                except (ConnectionError, OSError):
                    data = b""
                delay = self.latency + self._rng.uniform(-self.jitter, self.jitter) if self.latency else 0.0
                last_due = max(last_due, loop.time() + max(0.0, delay))
                chunks.put_nowait((last_due, data))
                if not data:
                    return

        async def write() -> None:
            while True:
                due, data = await chunks.get()
                await asyncio.sleep(max(0.0, due - loop.time()))
                await self._open.wait()
                if not data:
                    break
                try:
                    dst.write(data)
                    await dst.drain()
                except (ConnectionError, OSError):
                    break
            dst.close()

        await asyncio.gather(read(), write())


def robot_yaml(tmp_path: Path, grace: float) -> Path:
    """``configs/robot.yaml`` with ``link.grace`` set to ``grace`` [s], written in ``tmp_path``."""
    src = Path(__file__).resolve().parents[1] / "configs" / "robot.yaml"
    cfg = yaml.safe_load(src.read_text())
    cfg.setdefault("link", {})["grace"] = float(grace)
    out = tmp_path / f"robot-grace-{grace:g}.yaml"
    out.write_text(yaml.safe_dump(cfg))
    return out
