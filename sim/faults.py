"""Fault injection for the robot process (``namo-sim --faults``), for the reliability tests.

``--faults drop=0.1,dup=0.01,reorder=0.01,mute-actions``:

- ``drop=P``: each sensing message (``state/pose``, ``sensors/scan``, ``sensors/markers``) is
  lost with probability P;
- ``dup=P``: sent twice with probability P;
- ``reorder=P``: held back and sent after the next message of its key with probability P;
- ``mute-actions``: action goals are accepted but never finish and never report a status
  (a hung manipulator); a cancel still ends them. This one is a fault of the robot, not of the
  transport: :class:`sim.actions.Manipulator` plays it.

The injector acts on delivery only: every payload it puts is byte for byte the payload the
simulator emitted, and every reply (``sim/step`` with its ``statuses`` included) is the one
production sends. Draws come from ``numpy.random.default_rng([seed, 21])``, so a faulty
lockstep run repeats too. The step reply's ``last`` names the last seq really *sent* per key
(in production: every seq published), so a client never waits for a message that was dropped.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from namo_bt.transport import protocol as P

SENSING = (P.POSE, P.SCAN, P.MARKERS)
FAULT_STREAM = 21


class FaultSpecError(ValueError):
    """A ``--faults`` value that cannot be parsed."""


def parse_faults(text: str | None) -> dict:
    """``"drop=0.1,dup=0.01,mute-actions"`` -> ``{"drop": 0.1, "dup": 0.01, "mute_actions": True}``."""
    out = {"drop": 0.0, "dup": 0.0, "reorder": 0.0, "mute_actions": False}
    if not text:
        return out
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if item == "mute-actions":
            out["mute_actions"] = True
            continue
        name, _, value = item.partition("=")
        if name not in ("drop", "dup", "reorder"):
            raise FaultSpecError(f"--faults: unknown fault {name!r}; known: drop, dup, reorder, mute-actions")
        try:
            p = float(value)
        except ValueError:
            raise FaultSpecError(f"--faults: {name}={value!r} is not a probability") from None
        if not 0.0 <= p <= 1.0:
            raise FaultSpecError(f"--faults: {name}={p} must be in [0, 1]")
        out[name] = p
    if out["drop"] + out["dup"] + out["reorder"] > 1.0:
        raise FaultSpecError("--faults: drop + dup + reorder must not exceed 1")
    return out


class FaultInjector:
    """The delivery of the robot process's publications: sits between the simulator's
    ``emit`` and Zenoh's ``put``, in production too (a spec of zeros delivers everything once,
    in order). It changes only whether and when a payload is put, never the payload.

    Args:
        spec: from :func:`parse_faults` (``mute_actions`` is not a delivery fault: the
            server hands it to the simulator's manipulator)
        seed: the scenario seed
    """

    def __init__(self, spec: dict, seed: int):
        self.spec = spec
        self.faulty = any(spec.get(k, 0.0) > 0.0 for k in ("drop", "dup", "reorder"))
        self.counts = {"dropped": 0, "duplicated": 0, "reordered": 0}
        self.seed(seed)

    def seed(self, seed: int) -> None:
        """Restart the fault stream (on ``sim/reset``): seqs start at 0 again."""
        self.rng = np.random.default_rng([int(seed), FAULT_STREAM])
        self.sent = {k: -1 for k in SENSING}
        self.held: dict[str, tuple[int, bytes]] = {}
        self.step_sent: dict[str, int] = {}

    def send(self, name: str, data: bytes, seq: int, put: Callable[[bytes], None]) -> None:
        """Deliver ``data``, the message ``seq`` of key ``name``, through ``put`` and the faults."""
        if name not in SENSING:
            put(data)
            return
        if not self.faulty:
            put(data)
            self._sent(name, seq)
            return
        u = float(self.rng.random())
        drop, dup, reorder = self.spec["drop"], self.spec["dup"], self.spec["reorder"]
        held = self.held.pop(name, None)
        if u < drop:
            self.counts["dropped"] += 1
        elif u < drop + reorder and held is None:
            self.held[name] = (seq, data)  # goes out after the next message of this key
            self.counts["reordered"] += 1
        else:
            put(data)
            self._sent(name, seq)
            if u < drop + reorder + dup:
                put(data)
                self.counts["duplicated"] += 1
        if held is not None:
            put(held[1])
            self._sent(name, held[0])

    def _sent(self, name: str, seq: int) -> None:
        if seq > self.sent[name]:
            self.sent[name] = seq
            self.step_sent[name] = seq

    def take_step_sent(self) -> dict[str, int]:
        """The last seq sent per sensing key since the previous call (the step reply's ``last``)."""
        out, self.step_sent = self.step_sent, {}
        return out
