"""Helpers the tests against real peers share: waiting for a process's ready line, and the ROS 2
message definitions that zenoh-ros2-sdk cannot fetch here (it is given rosbags')."""

from __future__ import annotations

import subprocess
import time


def wait_ready(proc: subprocess.Popen, mark: str, timeout: float = 60.0) -> None:
    """Read ``proc``'s stdout until a line holds ``mark``; fail if it exits or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if mark in line:
            return
        assert proc.poll() is None, "exited before it was ready"
    raise AssertionError(f"no {mark!r} line")


def msg_definitions(store, typ: str) -> tuple[str, dict[str, str]]:
    """rosbags' concatenated definition of ``typ`` split into its own text and its dependencies'
    (``{"pkg/msg/Name": text}``)."""
    text, _ = store.generate_msgdef(typ, ros_version=2)
    parts = text.split("=" * 80 + "\n")
    deps = {}
    for part in parts[1:]:
        head, body = part.split("\n", 1)
        pkg, name = head.removeprefix("MSG: ").split("/")
        deps[f"{pkg}/msg/{name}"] = body
    return parts[0], deps
