"""The unit tests: no robot process, no Zenoh session, no browser, nothing started.

The guard below makes that a rule, not a habit: a test here that starts a process or opens a
Zenoh session fails at once with what it tried, so it goes to ``tests/integration/``.
"""

from __future__ import annotations

import subprocess

import pytest
import zenoh


class StartedSomething(AssertionError):
    """A unit test tried to start a process or open a Zenoh session."""


@pytest.fixture(autouse=True)
def nothing_started(monkeypatch):
    """Forbid subprocesses and Zenoh sessions for the test's duration."""

    def no_process(self, args, *a, **k):
        raise StartedSomething(f"a unit test started a process: {args!r} (tests/integration/ is for that)")

    def no_session(*a, **k):
        raise StartedSomething("a unit test opened a Zenoh session (tests/integration/ is for that)")

    monkeypatch.setattr(subprocess.Popen, "__init__", no_process)
    monkeypatch.setattr(zenoh, "open", no_session)
