"""A raw test client of ``namo-sim``, for the robot-process tests.

Not the executive's link (:class:`namo_bt.transport.link.RobotLink`, which the mission and the other
tests use): this one keeps every message it receives, truth and diagnostics included, sends raw
payloads and reads raw replies (malformed commands, error replies), which is what the tests of
the robot process need.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any, Callable

import zenoh
from waits import wait_until

from namo_bt.transport import protocol as P
from namo_bt.bench.perf_sim import QueryError, open_client, query
from namo_bt.transport.namo_wire import claim


class SimClient:
    """Subscribes to every robot → client key of ``namo/<robot>`` and records the messages."""

    TOPICS = {
        P.POSE: P.decode_pose,
        P.SCAN: P.decode_scan,
        P.MARKERS: P.decode_markers,
        P.TRUTH_POSE: json.loads,
        P.TRUTH_MOS: json.loads,
        P.TRUTH_COLLISIONS: json.loads,
        P.DIAGNOSTICS: json.loads,
        P.SIM_CLOCK: json.loads,
        "actions/load/status": P.decode_status,
        "actions/unload/status": P.decode_status,
    }

    def __init__(self, endpoint: str, robot: str = P.DEFAULT_ROBOT, connect_timeout: float = 10.0,
                 claim_robot: bool = True):
        self.robot = robot
        self.session = open_client(endpoint)
        self.lock = threading.Lock()
        self.msgs: dict[str, list] = {k: [] for k in self.TOPICS}
        self.undecodable = 0
        self.subs = [self.session.declare_subscriber(P.key(k, robot), self._cb(k, dec))
                     for k, dec in self.TOPICS.items()]
        self.cmd_pub = self.session.declare_publisher(P.key(P.CMD_VEL, robot), express=True,
                                                      congestion_control=zenoh.CongestionControl.BLOCK)
        self.seq = 0
        self.grant: P.Grant | None = None
        self.holder_token: Any = None
        deadline = time.monotonic() + connect_timeout
        while True:  # the first query right after connecting may find no route yet
            try:
                self.mission = self.get(P.SIM_MISSION, timeout=2.0)
                break
            except QueryError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        if claim_robot:  # commands need the robot's lease (sim/authority.py)
            self.grant, self.holder_token = claim(self.session, robot, holder="test SimClient")

    @property
    def key(self) -> bytes | None:
        """The lease's command key (None: not claimed)."""
        return self.grant.command_key if self.grant is not None else None

    def _cb(self, k: str, dec: Callable[[bytes], Any]) -> Callable[[Any], None]:
        def cb(sample: Any) -> None:
            try:
                m = dec(sample.payload.to_bytes())
            except (P.DecodeError, ValueError):  # counted: the tests check the robot sends none
                with self.lock:
                    self.undecodable += 1
                return
            with self.lock:
                self.msgs[k].append(m)
        return cb

    # ------------------------------------------------------------ helpers

    def get(self, name: str, payload: bytes = b"", timeout: float = 30.0) -> dict:
        return query(self.session, P.key(name, self.robot), payload, timeout, self.key)

    def clear(self) -> None:
        with self.lock:
            for v in self.msgs.values():
                v.clear()

    def last(self, k: str):
        with self.lock:
            return self.msgs[k][-1] if self.msgs[k] else None

    def all(self, k: str) -> list:
        with self.lock:
            return list(self.msgs[k])

    def wait_for(self, pred: Callable[[], object], timeout: float = 5.0) -> bool:
        return wait_until(pred, timeout)

    def wait_stamp(self, k: str, stamp: float, timeout: float = 2.0) -> bool:
        """Wait until a message on ``k`` with ``stamp`` >= the given one has arrived (Zenoh
        does not order messages of different keys)."""
        return self.wait_for(lambda: (m := self.last(k)) is not None and self._stamp(m) >= stamp - 1e-9, timeout)

    def _stamp(self, m) -> float:
        return m["stamp"] if isinstance(m, dict) else m.stamp

    def step(self, dt: float) -> float:
        """Advance the lockstep clock by dt; waits until the truth/pose of the new stamp arrived."""
        r = self.get(P.SIM_STEP, P.encode_step(dt, self.seq if self.seq > 0 else None))
        if not r.get("ok"):
            raise QueryError(str(r))
        stamp = r["stamp"]
        self.wait_for(lambda: (m := self.last(P.TRUTH_POSE)) is not None and m["stamp"] >= stamp - 1e-9
                      or round(stamp * 100) % 5 != 0, 5.0)
        return stamp

    def reset(self, scenario: str, seed: int) -> dict:
        """``sim/reset``; clears the recorded messages first."""
        self.clear()
        r = self.get(P.SIM_RESET, P.encode_reset(scenario, seed))
        if r.get("ok"):
            self.seq = 0
            self.wait_for(lambda: (m := self.last(P.TRUTH_POSE)) is not None and m["stamp"] == 0.0
                          and m["seq"] == 0, 5.0)
        return r

    def cmd(self, v: float, w: float) -> None:
        self.seq += 1
        lease = self.grant.lease if self.grant is not None else None
        self.put_raw(P.encode_cmd_vel(P.CmdVel(self.seq, v, w, lease)))

    def put_raw(self, payload: bytes) -> None:
        """Put ``payload`` on cmd/vel signed with the lease's key (the robot takes it as this
        holder's, then validates it)."""
        self.cmd_pub.put(payload, attachment=None if self.key is None else P.sign(self.key, payload))

    def drive(self, v: float, w: float, seconds: float, dt: float = 0.05) -> float:
        """Command (v, w) every step for ``seconds``; returns the final stamp."""
        stamp = 0.0
        for _ in range(int(round(seconds / dt))):
            self.cmd(v, w)
            stamp = self.step(dt)
        return stamp

    def goal(self, action: str, payload: bytes) -> dict:
        return query(self.session, P.action_key(action, "goal", self.robot), payload, sign_key=self.key)

    def cancel(self, action: str, goal_id: str | None = None) -> dict:
        payload = P.encode_json({"goal_id": goal_id}) if goal_id else b""
        return query(self.session, P.action_key(action, "cancel", self.robot), payload, sign_key=self.key)

    def truth_pose(self) -> dict:
        return self.last(P.TRUTH_POSE)

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        if self.holder_token is not None:
            self.holder_token.undeclare()
        self.session.close()
