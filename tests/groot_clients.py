"""Independent readers for the tests, written from BehaviorTree.CPP 4.10's headers, not from
namo_bt: a Groot2 client (``groot2_protocol.h``), a ``.btlog`` reader
(``bt_file_logger_v2.h``), and a Chrome DevTools Protocol client over Chromium's
``--remote-debugging-pipe`` (no websocket library needed).

Every wait here is bounded in time.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import random
import select
import shutil
import struct
import subprocess
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import zmq

# ------------------------------------------------------------------ Groot2 (groot2_protocol.h)


@dataclass
class Reply:
    """A Groot2 reply: the echoed header, the tree UUID and the body frames."""

    protocol: int
    type: int
    request_id: int
    tree_uuid: bytes
    body: list[bytes]


class GrootError(Exception):
    """The server answered ``"error", message``."""


class GrootClient:
    """A REQ client of a Groot2 server on 127.0.0.1:``port``; each exchange times out after
    ``timeout`` [s] (the socket is then rebuilt, as REQ needs)."""

    def __init__(self, port: int, timeout: float = 2.0):
        self.port, self.timeout = port, timeout
        self.context = zmq.Context()
        self.socket = self._socket()

    def _socket(self) -> zmq.Socket:
        s = self.context.socket(zmq.REQ)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.RCVTIMEO, int(self.timeout * 1000))
        s.setsockopt(zmq.SNDTIMEO, int(self.timeout * 1000))
        s.connect(f"tcp://127.0.0.1:{self.port}")
        return s

    def raw(self, frames: list[bytes]) -> list[bytes]:
        """Send ``frames`` as they are; the reply's frames."""
        try:
            self.socket.send_multipart(frames)
            return self.socket.recv_multipart()
        except zmq.Again:
            self.socket.close(linger=0)
            self.socket = self._socket()
            raise TimeoutError(f"no reply from port {self.port} within {self.timeout} s") from None

    def request(self, kind: str, body: bytes | None = None, protocol: int = 2) -> Reply:
        """One request: ``uint8 protocol, uint8 type, uint32 LE id`` (+ ``body``)."""
        request_id = random.getrandbits(32)
        frames = [struct.pack("<BBI", protocol, ord(kind), request_id)]
        if body is not None:
            frames.append(body)
        reply = self.raw(frames)
        if reply[0] == b"error":
            raise GrootError(reply[1].decode())
        head = reply[0]
        assert len(head) == 22, f"reply header of {len(head)} bytes, not 6 + 16"
        p, t, i = struct.unpack("<BBI", head[:6])
        assert (t, i) == (ord(kind), request_id), "the reply echoes the request's type and id"
        return Reply(p, t, i, head[6:], reply[1:])

    def tree(self) -> str:
        return self.request("T").body[0].decode()

    def statuses(self) -> list[tuple[int, int]]:
        """STATUS: ``(uid, status)`` for every node, 3 bytes each."""
        body = self.request("S").body[0]
        assert len(body) % 3 == 0
        return [struct.unpack_from("<HB", body, i) for i in range(0, len(body), 3)]

    def close(self) -> None:
        self.context.destroy(linger=0)


def uids_of(xml: str) -> dict[str, int]:
    """``name`` (or the SubTree's ``_fullpath``) -> ``_uid`` for every node of a FULLTREE XML."""
    out = {}
    for tree in ET.fromstring(xml).findall("BehaviorTree"):
        for elem in tree.iter():
            if "_uid" in elem.attrib:
                out[elem.get("name") or elem.get("_fullpath", "")] = int(elem.get("_uid"))
    return out


def tags_of(xml: str) -> dict[int, str]:
    """``_uid`` -> tag of every node of a FULLTREE XML."""
    return {int(e.get("_uid")): e.tag for t in ET.fromstring(xml).findall("BehaviorTree")
            for e in t.iter() if "_uid" in e.attrib}


# ------------------------------------------------------------ .btlog (bt_file_logger_v2.h)


@dataclass
class BtLog:
    xml: str
    first_usec: int
    transitions: list[tuple[int, int, int]]  # (µs since the first timestamp, uid, status)


def read_btlog(path: Path) -> BtLog:
    """``"BTCPP4-FileLogger2"``, uint8 1, int32 LE n, n bytes of XML, int64 LE first [µs],
    then 9-byte transitions (uint48 LE µs, uint16 LE uid, uint8 status)."""
    data = Path(path).read_bytes()
    magic = b"BTCPP4-FileLogger2"
    assert data[:len(magic)] == magic, data[:32]
    at = len(magic)
    assert data[at] == 1, "protocol byte"
    (n,) = struct.unpack_from("<i", data, at + 1)
    at += 5
    xml = data[at:at + n].decode()
    at += n
    (first,) = struct.unpack_from("<q", data, at)
    at += 8
    rest = data[at:]
    assert len(rest) % 9 == 0, f"{len(rest)} bytes of transitions is not a multiple of 9"
    transitions = [(int.from_bytes(rest[i:i + 6], "little"),) + struct.unpack_from("<HB", rest, i + 6)
                   for i in range(0, len(rest), 9)]
    return BtLog(xml, first, transitions)


def statuses_at(log: BtLog, usec: int) -> dict[int, int]:
    """Every uid's status after the transitions up to ``usec`` [µs since the first]."""
    out = {uid: 0 for uid in tags_of(log.xml)}
    for t, uid, status in log.transitions:
        if t <= usec:
            out[uid] = status
    return out


# ------------------------------------------------------ Chromium over --remote-debugging-pipe


def chromium() -> str | None:
    """The Chromium executable (Debian's ``chromium``), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


class Chromium:
    """A headless Chromium driven by CDP over its pipe (fd 3 in, fd 4 out; NUL-separated
    JSON). One page, attached with a flat session."""

    def __init__(self, width: int = 1400, height: int = 1000, timeout: float = 30.0):
        exe = chromium()
        assert exe is not None
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="namo-chromium-")
        to_chrome_r, self._to_chrome = os.pipe()
        self._from_chrome, from_chrome_w = os.pipe()

        def fds() -> None:  # in the child: the pipe ends Chromium expects as fd 3 and fd 4
            # moved out of the way first: either end may itself be fd 3 or 4
            r, w = fcntl.fcntl(to_chrome_r, fcntl.F_DUPFD, 10), fcntl.fcntl(from_chrome_w, fcntl.F_DUPFD, 10)
            os.dup2(r, 3)
            os.dup2(w, 4)

        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--remote-debugging-pipe",
             "--no-first-run", "--hide-scrollbars", f"--window-size={width},{height}",
             f"--user-data-dir={self.profile}",
             "about:blank"],
            # close_fds would close 3 and 4 after fds(); Python's own fds are not inheritable
            preexec_fn=fds, close_fds=False, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            if time.monotonic() > deadline:
                raise TimeoutError("no message from Chromium")
            ready, _, _ = select.select([self._from_chrome], [], [], 0.2)
            if ready:
                chunk = os.read(self._from_chrome, 1 << 20)
                if not chunk:
                    raise EOFError("Chromium closed its pipe")
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, session: bool = False, **params) -> dict:
        """One CDP command; its result (events seen meanwhile go to :attr:`events`)."""
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self._to_chrome, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def page(self, method: str, **params) -> dict:
        return self.call(method, session=True, **params)

    def evaluate(self, expression: str):
        """A JavaScript expression's value in the page."""
        result = self.page("Runtime.evaluate", expression=expression, returnByValue=True,
                           awaitPromise=True)
        if "exceptionDetails" in result:
            raise RuntimeError(result["exceptionDetails"])
        return result["result"].get("value")

    def open(self, url: str) -> None:
        """Load ``url`` afresh (by way of about:blank, so that only a fragment changed loads
        too) and wait (bounded) for its load event; :attr:`events` then holds its events."""
        self.page("Page.enable")
        self.page("Network.enable")
        for target in ("about:blank", url):
            self.events.clear()
            self.page("Page.navigate", url=target)
            deadline = time.monotonic() + self.timeout
            while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"{target} did not load")
                self.events.append(self._read(deadline))

    def screenshot(self) -> bytes:
        """A PNG of the page as shown."""
        return base64.b64decode(self.page("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        try:
            self.call("Browser.close")
        except (OSError, TimeoutError, EOFError, RuntimeError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)
        os.close(self._to_chrome)
        os.close(self._from_chrome)
        shutil.rmtree(self.profile, ignore_errors=True)
