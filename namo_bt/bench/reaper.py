"""Stops a worker's robot processes when the worker dies: ``python -m namo_bt.bench.reaper``.

A robot process runs in a session of its own (so that a Ctrl-C meant for the driver does not hit
it), so it outlives a worker that is killed (SIGKILL, the OOM killer, ``ray stop``) and would
idle on its port for good. The worker starts this small process with a pipe to its stdin and
writes ``+PID`` for each robot process it starts and ``-PID`` for each it stopped itself. The
pipe closes when the worker exits, however it exits: then every robot process still named is
stopped (SIGTERM, a bounded wait, SIGKILL) and the reaper exits.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


class Reaper:
    """The worker's side: starts the reaper and names robot processes to it.

    Args:
        log: where the reaper's own output goes (a file object, or None to drop it)
    """

    def __init__(self, log=None):
        self.proc = subprocess.Popen([sys.executable, "-m", "namo_bt.bench.reaper"], stdin=subprocess.PIPE,
                                     stdout=log or subprocess.DEVNULL, stderr=subprocess.STDOUT,
                                     start_new_session=True, text=True)

    def _say(self, line: str) -> None:
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):  # the reaper is gone: nothing to tell it
            pass

    def watch(self, pid: int) -> None:
        """Stop ``pid``'s process group if the worker dies before :meth:`forget`."""
        self._say(f"+{pid}")

    def forget(self, pid: int) -> None:
        """``pid`` was stopped by the worker itself."""
        self._say(f"-{pid}")

    def close(self, timeout: float = 5.0) -> None:
        """End the reaper (what it still watches is stopped), bounded by ``timeout`` [s]."""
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


def _stop_group(pid: int, timeout: float = 5.0) -> None:
    """SIGTERM to ``pid``'s process group, up to ``timeout`` [s] for it to go, then SIGKILL."""
    try:
        os.killpg(pid, signal.SIGTERM)
    except (ProcessLookupError, PermissionError):
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pid, 0)
        except (ProcessLookupError, PermissionError):
            return
        time.sleep(0.05)
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def main() -> int:
    watched: set[int] = set()
    for line in sys.stdin:  # ends when the worker closes the pipe or dies
        line = line.strip()
        try:
            pid = int(line[1:])
        except ValueError:
            continue
        if line.startswith("+"):
            watched.add(pid)
        elif line.startswith("-"):
            watched.discard(pid)
    for pid in sorted(watched):
        print(f"reaper: the worker is gone; stopping robot process {pid}", flush=True)
        _stop_group(pid)
    return 0


if __name__ == "__main__":
    sys.exit(main())
