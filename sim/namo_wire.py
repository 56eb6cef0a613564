"""The namo wire of the robot process: this project's keys under ``namo/<robot>`` (docs/protocol.md).

Subscribers of ``cmd/vel`` and of the holders' liveliness tokens, the queryables
``authority/claim``, ``sim/step``, ``sim/reset``, ``sim/mission`` and the actions' ``goal`` and
``cancel``, the robot's liveliness token, and a publisher per key, every payload signed with the
lease's sensing key (:mod:`sim.authority`: who may command the robot). The ROS 2 wire keeps a
:class:`NamoWire` of its own for what stays on the namo keys there (the truth, ``diagnostics``,
``sim/mission``).
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING, Any, Callable

import zenoh

from namo_bt.config import ConfigError
from namo_bt.transport import protocol as P
from .authority import Authority
from .server import Request, direct, payload_of, attachment_of

if TYPE_CHECKING:
    from .server import Server

log = logging.getLogger("namo-sim")

TOKEN_QUERY_TIMEOUT = 1.0  # [s wall] asking Zenoh whether a holder's liveliness token is there
#: what a full namo wire serves; the ROS 2 wire's own namo part serves only the mission
SERVED = ("cmd", "claim", "release", "step", "reset", "mission", "goal", "cancel")


class NamoWire:
    """The namo wire's side of a :class:`sim.server.Server`.

    Args:
        server: the server it serves
        serves: the request kinds it declares subscribers and queryables for (:data:`SERVED`),
            and whether it declares the robot's liveliness token (``alive``)
        alive: declare ``alive`` (the ROS 2 wire has its node's tokens instead)
    """

    def __init__(self, server: Server, serves: tuple[str, ...] = SERVED, alive: bool = True):
        self.server = server
        self.robot = server.robot
        self.serves, self.alive = serves, alive
        # the grace: on the robot clock, or on the wall clock in lockstep, where the robot clock
        # stops with the link (nobody steps it through an outage)
        self.authority = Authority(self._token_alive, self._on_authority_change,
                                   grace=server.robot_cfg.link.grace, clock=self._grace_clock,
                                   statuses=self._recent_statuses)
        self.pubs: dict[str, Any] = {}
        self.decls: list[Any] = []
        self.token: Any = None  # the robot's liveliness token, withdrawn first at shutdown
        every = {"cmd": self._on_cmd_request, "step": self._on_step, "reset": self._on_reset,
                 "mission": self._on_mission, "goal": self._on_goal, "cancel": self._on_cancel,
                 "claim": self._on_claim, "release": self._on_release, "holder_gone": self._on_holder_gone,
                 "holder_back": self._on_holder_back}
        self.handlers: dict[str, Callable[[Request], None]] = {
            kind: h for kind, h in every.items()
            if kind in serves or (kind in ("holder_gone", "holder_back") and "claim" in serves)}

    def diagnostics(self) -> dict:
        """The ``authority`` and ``published`` blocks of ``diagnostics``."""
        return {"authority": self.authority.as_dict(), "published": self.server.published()}

    def _key(self, name: str) -> str:
        return P.key(name, self.robot)

    def declare(self) -> None:
        """The subscribers, queryables and liveliness token of the kinds served."""
        s, cb = self.server.session, self.server.query_cb
        if "cmd" in self.serves:
            self.decls.append(s.declare_subscriber(self._key(P.CMD_VEL), direct(self._on_cmd)))
        if "claim" in self.serves:
            self.decls.append(s.liveliness().declare_subscriber(self._key(P.HOLDER_TOKEN) + "/*",
                                                                direct(self._on_holder_token)))
        for kind, key in (("claim", P.AUTHORITY_CLAIM), ("release", P.AUTHORITY_RELEASE), ("step", P.SIM_STEP),
                          ("reset", P.SIM_RESET), ("mission", P.SIM_MISSION)):
            if kind in self.serves:
                self.decls.append(s.declare_queryable(self._key(key), direct(cb(kind, None))))
        for action in P.ACTIONS:
            for kind in ("goal", "cancel"):
                if kind in self.serves:
                    self.decls.append(s.declare_queryable(P.action_key(action, kind, self.robot),
                                                          direct(cb(kind, action))))
        if self.alive:
            self.token = s.liveliness().declare_token(self._key(P.ALIVE))

    def publication(self, name: str, msg: Any) -> tuple[bytes, Callable[[bytes], None]]:
        """``msg`` on ``namo/<robot>/<name>``, signed: its payload and its put."""
        pub = self.pubs.get(name)
        if pub is None:
            # action status and diagnostics must not be dropped under load; sensing may be
            cc = (zenoh.CongestionControl.BLOCK if name.startswith("actions/") or name == P.DIAGNOSTICS
                  else zenoh.CongestionControl.DROP)
            pub = self.pubs[name] = self.server.session.declare_publisher(self._key(name), congestion_control=cc)
        key = self.authority.sensing_key

        def put(d: bytes) -> None:
            # signed: an executive believes only what this process published (sim/authority.py)
            pub.put(d, attachment=P.sign(key, d))
        return P.encode_publication(name, msg), put

    # ------------------------------------------------------------ zenoh side

    def _on_cmd(self, sample: Any) -> None:
        # an unbounded queue: never raises
        self.server.q.put(Request("cmd", None, payload_of(sample), attachment_of(sample)))

    def _on_holder_token(self, sample: Any) -> None:
        kind = "holder_back" if sample.kind == zenoh.SampleKind.PUT else "holder_gone"
        self.server.q.put(Request(kind, str(sample.key_expr).rsplit("/", 1)[-1], None))

    def _grace_clock(self) -> float:
        """The clock of the lease's grace [s]: the robot clock, the wall clock in lockstep."""
        return time.monotonic() if self.server.lockstep else self.server.sim.stamp

    def _recent_statuses(self) -> list[dict]:
        """What a grant tells of the robot's last goals."""
        return self.server.sim.recent_statuses()

    def tick(self) -> None:
        """Once a loop of the server: a lease kept through its grace lapses at the grace's end."""
        self.authority.expire()

    def _token_alive(self, token: str) -> bool:
        """Whether the liveliness token ``authority/holder/<token>`` is there (bounded query)."""
        key = P.key(P.HOLDER_TOKEN, self.robot) + "/" + token
        try:
            return any(r.ok is not None for r in self.server.session.liveliness().get(key, timeout=TOKEN_QUERY_TIMEOUT))
        except zenoh.ZError as exc:
            log.warning("liveliness query %s failed: %s", key, exc)
            return False

    # ------------------------------------------------------------- main loop

    def _on_cmd_request(self, req: Request) -> None:
        payload = req.payload if req.payload is not None else b""
        counts = self.server.sim.counters.cmd_vel
        refused = self.authority.check(payload, req.mac)
        if refused:
            counts[refused] += 1
            return
        stale = counts["stale"]
        self.server.sim.on_cmd_vel(payload)
        if counts["stale"] > stale and self.authority.current is not None:
            self.authority.current.stale += 1

    def _holder(self) -> str | None:
        cur = self.authority.current
        return cur.holder if cur is not None else None

    def _refusal(self, reason: str) -> str:
        """The words of a refused command's reply."""
        cur = self.authority.current
        holder = f"the robot is held by {cur.holder}" if cur else "nobody holds the robot"
        return f"{reason.replace('_', ' ')}: {holder}; claim it on {P.AUTHORITY_CLAIM}"

    def _on_claim(self, req: Request) -> None:
        req.reply = self.authority.claim(req.payload or b"", self.server.sim.stamp, self.server.published())

    def _on_holder_gone(self, req: Request) -> None:
        self.authority.token_gone(req.arg)

    def _on_holder_back(self, req: Request) -> None:
        self.authority.token_back(req.arg)

    def _on_release(self, req: Request) -> None:
        req.reply = self.authority.release(req.payload or b"", req.mac)

    def _on_authority_change(self, what: str) -> int:
        """A lease was granted, taken over or lapsed: the robot stops (the new holder starts
        from rest, with fresh seqs), a running goal is canceled (it was the old holder's), and
        ``diagnostics`` tells every executive at once."""
        sim = self.server.sim
        if what == "renewed":  # the same holder, back after an outage: its lease and goal go on
            sim.publish_diagnostics()
            return sim.seqs["diagnostics"] - 1
        sim.base.new_lease()
        running = sim.actions.server.current
        if running is not None:
            sim.actions.cancel(running.action, None)
        sim.publish_diagnostics()
        return sim.seqs["diagnostics"] - 1

    def _on_step(self, req: Request) -> None:
        """``sim/step {dt[, cmd_seq]}`` -> ``{ok, stamp, last, statuses}`` (lockstep only)."""
        sim = self.server.sim
        if not self.server.lockstep:
            req.reply = P.error_reply("sim/step refused: the clock is realtime")
            return
        held = self.authority.held_by_other(req.payload or b"", req.mac)
        if held:
            sim.counters.queries["foreign"] += 1
            req.reply = P.error_reply(f"sim/step refused: {held}", holder=self._holder())
            return
        try:
            dt, cmd_seq = P.decode_step_request(req.payload or b"")
        except P.DecodeError as exc:
            sim.counters.queries["malformed"] += 1
            req.reply = P.error_reply(f"bad step: {exc.reason}")
            return
        if cmd_seq is not None and sim.cmd_seq_seen < cmd_seq:
            self.server.await_cmd(cmd_seq)
        sim.step_statuses.clear()
        self.server.delivery.take_step_sent()
        self.server.held = []  # released by _handle once the reply is sent
        stamp = sim.step(dt)
        # the last seq sent during this step on each sensing key: a client waits for these, so
        # its next read holds exactly this step's sensing whatever order its callbacks ran in;
        # the action statuses of this step ride on the reply too: Zenoh may deliver the status
        # put after the reply, and a lockstep run must see it this step
        req.reply = P.encode_json({"ok": True, "stamp": stamp, "last": self.server.delivery.take_step_sent(),
                                   "statuses": list(sim.step_statuses)})

    def _on_reset(self, req: Request) -> None:
        """``sim/reset {scenario, seed}`` -> the new mission; a bad file leaves the old one."""
        held = self.authority.held_by_other(req.payload or b"", req.mac)
        if held:
            self.server.sim.counters.queries["foreign"] += 1
            req.reply = P.error_reply(f"sim/reset refused: {held}", holder=self._holder())
            return
        try:
            r = P.decode_reset(req.payload or b"")
        except P.DecodeError as exc:
            self.server.sim.counters.queries["malformed"] += 1
            req.reply = P.error_reply(f"bad reset: {exc.reason}")
            return
        self.server.delivery.seed(r["seed"])
        try:
            self.server.sim.reset(r["scenario"], r["seed"])
        except ConfigError as exc:
            # files are read and checked before the world is touched: the running scenario
            # continues unchanged
            req.reply = P.error_reply(str(exc))
            return
        self.server.t_wall0, self.server.t_sim0 = time.monotonic(), self.server.sim.stamp
        req.reply = P.encode_json(self.server.sim.mission_reply())

    def _on_mission(self, req: Request) -> None:
        """``sim/mission`` -> the current mission."""
        req.reply = P.encode_json(self.server.sim.mission_reply())

    def _on_goal(self, req: Request) -> None:
        payload = req.payload if req.payload is not None else b""
        refused = self.authority.check(payload, req.mac)
        if refused:
            self.server.sim.counters.goals[refused] += 1
            req.reply = P.encode_goal_reply(False, None, self._refusal(refused))
            return
        req.reply = self.server.sim.goal(req.arg, payload)

    def _on_cancel(self, req: Request) -> None:
        refused = self.authority.check(req.payload or b"", req.mac)
        if refused:
            self.server.sim.counters.goals[refused] += 1
            req.reply = P.encode_goal_reply(False, None, self._refusal(refused))
            return
        req.reply = self.server.sim.cancel(req.arg, req.payload)

    def close(self) -> None:
        """Withdraw every declaration and publisher."""
        for obj in [*([self.token] if self.token is not None else []), *self.decls, *self.pubs.values()]:
            try:
                obj.undeclare()
            except zenoh.ZError as exc:
                log.warning("undeclare at shutdown: %s", exc)
        self.token, self.decls, self.pubs = None, [], {}
