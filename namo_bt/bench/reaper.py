"""Stops a worker's robot processes when the worker dies: ``python -m namo_bt.bench.reaper TOKEN``.

A robot process runs in a session of its own (so that a Ctrl-C meant for the driver does not hit
it), so it outlives a worker that is killed (SIGKILL, the pool's SIGTERM, the OOM killer, ``ray
stop``) and would idle on its port for good. :class:`Reaper` marks the worker's environment with
a token that every robot process it starts from then on inherits (also one it dies starting),
and starts this small process with a pipe to its stdin. The pipe closes when the worker closes
the reaper or exits, however it exits: then every process that still carries the token is
stopped (SIGTERM to its process group, a bounded wait, SIGKILL) and the reaper exits.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

#: the environment variable that carries the token
ENV = "NAMO_BENCH_REAPER"


class Reaper:
    """The worker's side: starts the reaper and marks the worker's environment for it.

    Args:
        log: where the reaper's own output goes (a file object, or None to drop it)
    """

    def __init__(self, log=None):
        self.token = uuid.uuid4().hex
        self._before = os.environ.get(ENV)
        env = {k: v for k, v in os.environ.items() if k != ENV}
        self.proc = subprocess.Popen([sys.executable, "-m", "namo_bt.bench.reaper", self.token],
                                     stdin=subprocess.PIPE, stdout=log or subprocess.DEVNULL,
                                     stderr=subprocess.STDOUT, start_new_session=True, env=env)
        os.environ[ENV] = self.token

    def close(self, timeout: float = 10.0) -> None:
        """End the reaper (what still carries the token is stopped), bounded by ``timeout`` [s]."""
        if self._before is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = self._before
        try:
            if self.proc.stdin is not None:
                self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout)

    def __enter__(self) -> Reaper:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def marked(token: str) -> list[int]:
    """The live processes whose environment carries ``token``."""
    mark = f"{ENV}={token}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if mark in (entry / "environ").read_bytes().split(b"\0"):
                found.append(int(entry.name))
        except OSError:  # gone, or not ours to read
            continue
    return found


def _stop_group(pid: int, timeout: float = 5.0) -> None:
    """SIGTERM to ``pid``'s process group, up to ``timeout`` [s] for it to go, then SIGKILL."""
    try:
        group = os.getpgid(pid)
        if group != pid:  # not a group leader (a robot process always is): that process alone
            os.kill(pid, signal.SIGKILL)
            return
        os.killpg(group, signal.SIGTERM)
    except (ProcessLookupError, PermissionError):
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(group, 0)
        except (ProcessLookupError, PermissionError):
            return
        time.sleep(0.05)
    try:
        os.killpg(group, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python -m namo_bt.bench.reaper TOKEN", file=sys.stderr)
        return 2
    while sys.stdin.buffer.read(4096):  # until the worker closes the pipe or dies
        pass
    for pid in marked(argv[0]):
        print(f"reaper: stopping process {pid} of a worker that is gone", flush=True)
        _stop_group(pid)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
