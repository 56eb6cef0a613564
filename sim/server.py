"""The robot process served over Zenoh (``namo-sim``, started by :mod:`sim.main`): one server,
on the namo wire (:class:`sim.namo_wire.NamoWire`) or the ROS 2 wire (:class:`sim.ros2_wire.Ros2Wire`).

The main thread owns PyBullet. Zenoh callbacks (their own threads) only put requests on one
FIFO queue, in arrival order, a query with its request; the main loop replies to each query
once it has handled it (any exception becomes an ``{ok: false, error}`` reply, never a silent
empty answer). The simulator emits message objects; the wire encodes each one and names the
publisher it goes to; the server delivers it (through the fault injector of the tests).

Clocks: ``lockstep`` advances only on ``sim/step {dt}``; ``realtime --rtf X`` advances the
robot clock at X times the wall clock (``sim/step`` is then refused).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import zenoh

from namo_bt.transport import protocol as P
from namo_bt.transport.arguments import add_clock_arguments, add_wire_arguments
from namo_bt.config import load_robot_config
from .truth import load_truth_config
from .faults import FaultInjector, parse_faults
from .physics import DT

TRACE = bool(os.environ.get("NAMO_SIM_TRACE"))
PROFILE_ENV = "NAMO_SIM_PROFILE"  # a file: the serving loop runs under cProfile, its stats go there
CMD_WAIT = 1.0  # [s wall] a step with cmd_seq waits at most this long for that cmd/vel
SENSING_SEQ = {P.POSE: "pose", P.SCAN: "scan", P.MARKERS: "markers"}  # key -> Simulator.seqs name


log = logging.getLogger("namo-sim")


@dataclass
class Request:
    """One input for the main loop, in arrival order: ``kind`` (a key of
    :attr:`Server.handlers`), ``arg`` (the action name of goal / cancel), the payload; a query
    waits on ``done`` for ``reply``."""

    kind: str
    arg: Any
    payload: bytes | None
    mac: bytes | None = None  # the Zenoh attachment: a command's signature (sim/authority.py)
    done: threading.Event = field(default_factory=threading.Event)
    reply: bytes = b""
    query: Any = None  # the Zenoh query the main loop answers with ``reply`` (None: no query here)


def direct(callback: Callable[[Any], None]) -> Any:
    """``callback`` run on Zenoh's receiving thread (not handed to a Python thread of its own,
    zenoh-python's default): every callback here only puts a request on the queue. Falls back
    to the plain callback where zenoh-python lacks the (unstable) option."""
    try:
        return zenoh.handlers.Callback(callback, indirect=False)
    except TypeError:
        return callback


def payload_of(sample_or_query: Any) -> bytes | None:
    """A Zenoh sample's or query's payload (None: none)."""
    p = getattr(sample_or_query, "payload", None)
    if p is None:
        return None
    return bytes(p.to_bytes())


def attachment_of(sample_or_query: Any) -> bytes | None:
    """A Zenoh sample's or query's attachment (None: none)."""
    a = getattr(sample_or_query, "attachment", None)
    return None if a is None else bytes(a.to_bytes())


class Wire(Protocol):
    """One wire's side of the robot process (:mod:`sim.namo_wire`, :mod:`sim.ros2_wire`)."""

    handlers: dict[str, Callable[[Request], None]]  # request kind -> its handler on the main loop

    def diagnostics(self) -> dict: ...

    def declare(self) -> None: ...

    def tick(self) -> None: ...

    def publication(self, name: str, msg: Any) -> tuple[bytes, Callable[[bytes], None]] | None: ...

    def close(self) -> None: ...


class Server:
    """``namo-sim``: one :class:`sim.engine.Simulator` served on one Zenoh session, over a wire.

    Args:
        args: the parsed command line (:func:`parse_args`)
        wire: builds the wire on this server (``NamoWire`` or ``Ros2Wire``); it declares its
            subscribers, queryables and tokens once the session is open
    """

    def __init__(self, args: argparse.Namespace, wire: Callable[[Server], Wire]):
        from .engine import Simulator  # PyBullet loads here, after the arguments were checked

        self.args = args
        self.robot = args.robot
        self.q: queue.Queue[Request] = queue.Queue()
        self.deferred: list[Request] = []
        self.stop = threading.Event()
        self.lockstep = args.clock == "lockstep"
        spec = parse_faults(args.faults)  # FaultSpecError -> exit 2
        self.delivery = FaultInjector(spec, args.seed)
        self.session: Any = None
        # During a lockstep step: the publications nobody waits for before the step's reply
        # (every key but the sensing the reply's ``last`` names), put right after the reply,
        # so the executive ticks while they go out. Each is byte for byte what was emitted.
        self.held: list[tuple[str, bytes, int, Callable[[bytes], None]]] | None = None
        self.robot_cfg = load_robot_config(args.robot_config)  # ConfigError -> exit 2; the wire reads link.grace
        truth = load_truth_config(args.truth_config)  # ConfigError -> exit 2
        self.wire = wire(self)
        self.handlers: dict[str, Callable[[Request], None]] = dict(self.wire.handlers)
        self.sim = Simulator(self.robot_cfg, gui=args.gui, emit=self._emit, images=args.images, truth=truth)
        self.sim.hung_manipulator = spec["mute_actions"]
        self.sim.diagnostics_extra = self.wire.diagnostics
        self.sim.reset(args.scenario, args.seed)  # ConfigError -> exit 2 before any Zenoh
        # lockstep: an image due at a step's end is rendered after the step's reply (_handle),
        # while the executive ticks, instead of delaying the reply (set after the first reset,
        # whose sensing goes nowhere: no session yet)
        self.sim.defer_images = self.lockstep
        self.t_wall0, self.t_sim0 = time.monotonic(), self.sim.stamp
        cfg = P.zenoh_config(listen=[args.listen], connect=args.connect or None, mode=args.mode,
                             lease_ms=args.lease_ms)
        self.session = zenoh.open(P.zenoh_session_config(cfg, args.zenoh_config))
        self.wire.declare()

    def published(self) -> dict[str, int]:
        """Per sensing key, the seq its next message will have: a client counts what it never
        received (``diagnostics.published``, the claim's reply)."""
        return {key: self.sim.seqs[name] for key, name in SENSING_SEQ.items()}

    # ------------------------------------------------------------ zenoh side

    def _emit(self, name: str, msg: Any) -> None:
        """The simulator's output: encoded by the wire, through the delivery (faults) to its
        publisher."""
        if self.session is None:  # during the first reset, before the session exists
            return
        out = self.wire.publication(name, msg)
        if out is None:
            return
        data, put = out
        seq_name = SENSING_SEQ.get(name)
        seq = self.sim.seqs[seq_name] - 1 if seq_name else -1
        if self.held is not None and seq_name is None:
            self.held.append((name, data, seq, put))  # after the step's reply: nobody waits for it
            return
        self.delivery.send(name, data, seq, put)

    def _release_held(self) -> None:
        """Put what a step held back (truth, clock, diagnostics, statuses), in emission order."""
        held, self.held = self.held, None
        for name, data, seq, put in held or ():
            self.delivery.send(name, data, seq, put)

    def query_cb(self, kind: str, arg: Any) -> Callable[[Any], None]:
        """The callback of a queryable: the query goes on the queue with its request, and the
        main loop replies to it as soon as it has handled it (:meth:`_answer`). The callback
        thread does not wait for the main loop and hand the reply back: that hand-off cost a
        thread switch on every ``sim/step``."""
        def cb(query: Any) -> None:
            self.q.put(Request(kind, arg, payload_of(query), attachment_of(query), query=query))
        return cb

    @staticmethod
    def _answer(req: Request) -> None:
        """Send ``req.reply`` to the query of ``req`` (if it came as one) and finalise it."""
        query, req.query = req.query, None
        if query is None:
            return
        try:
            query.reply(query.key_expr, req.reply)
        except zenoh.ZError as exc:  # the querier left or the session closed
            log.warning("reply on %s not sent: %s", query.key_expr, exc)
        finally:
            try:
                query.drop()  # finalised: the querier's get ends now, not at its timeout
            except zenoh.ZError as exc:
                log.debug("query drop: %s", exc)

    # ------------------------------------------------------------- main loop

    def _handle(self, req: Request) -> None:
        """Run ``req``'s handler on the main thread; any error becomes an error reply."""
        if TRACE:
            log.warning("trace %s %.2f %r", req.kind, self.sim.stamp, req.payload[:40] if req.payload else b"")
        try:
            self.handlers[req.kind](req)
        except Exception as exc:  # counted, logged and answered: a query never goes unanswered
            self.sim.counters.queries["errors"] += 1
            log.error("%s request failed", req.kind, exc_info=True)
            req.reply = P.error_reply(f"internal error: {type(exc).__name__}: {exc}")
        finally:
            self._answer(req)
            self._release_held()
            self._flush_image()
            req.done.set()

    def _flush_image(self) -> None:
        """Render and put an image the request left due (lockstep): after the reply, so the
        executive ticks meanwhile; a failure is logged and counted, the loop goes on."""
        try:
            self.sim.flush_image()
        except Exception:  # noqa: BLE001 - an image is never worth the robot process
            self.sim.counters.queries["errors"] += 1
            log.error("camera image not published", exc_info=True)

    def await_cmd(self, cmd_seq: int) -> None:
        """Apply cmd/vel messages still in flight up to ``cmd_seq`` (bounded wait); other
        requests that arrive meanwhile are handled after the step, in their order."""
        deadline = time.monotonic() + CMD_WAIT
        while self.sim.cmd_seq_seen < cmd_seq:
            left = deadline - time.monotonic()
            if left <= 0:
                self.sim.counters.queries["cmd_wait_timeouts"] += 1
                return
            try:
                req = self.q.get(timeout=left)
            except queue.Empty:
                continue
            if req.kind == "cmd":
                self._handle(req)
            else:
                self.deferred.append(req)

    def run(self) -> None:
        """Print the ready line, then serve until :attr:`stop` is set."""
        assert self.sim.scenario is not None  # loaded in __init__
        print(f"namo-sim ready: robot={self.robot} listen={self.args.listen} "
              f"scenario={self.sim.scenario.name} seed={self.sim.seed} clock={self.args.clock}"
              + (f" rtf={self.args.rtf}" if not self.lockstep else "")
              + (f" wire={self.args.wire}" if getattr(self.args, "wire", "namo") != "namo" else ""),
              flush=True)
        if self.lockstep:
            while not self.stop.is_set():
                self.wire.tick()
                if self.deferred:
                    req = self.deferred.pop(0)
                else:
                    try:
                        req = self.q.get(timeout=0.1)
                    except queue.Empty:
                        continue
                self._handle(req)
        else:
            self._run_realtime()

    def _run_realtime(self) -> None:
        rtf = self.args.rtf
        self.t_wall0, self.t_sim0 = time.monotonic(), self.sim.stamp
        while not self.stop.is_set():
            self.wire.tick()
            while True:
                try:
                    self._handle(self.q.get_nowait())
                except queue.Empty:
                    break
            due = self.t_sim0 + (time.monotonic() - self.t_wall0) * rtf
            n = 0
            while self.sim.stamp + DT <= due + 1e-9 and n < 50:
                self.sim.advance()
                n += 1
            if n == 50:  # cannot keep up: do not accumulate a backlog
                self.t_wall0, self.t_sim0 = time.monotonic(), self.sim.stamp
            wait = (self.sim.stamp + DT - due) / rtf
            if wait > 0:
                time.sleep(min(wait, 0.05))

    def close(self) -> None:
        """Answer the queries still waiting, let the wire withdraw its declarations, close the
        session."""
        for req in self.deferred + list(self.q.queue):
            req.reply = P.error_reply("shutting down")
            self._answer(req)
            req.done.set()
        self.wire.close()
        try:
            self.session.close()
        except zenoh.ZError as exc:
            log.warning("session close at shutdown: %s", exc)
        self.sim.close()


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The ``namo-sim`` command line (exits 2 on a bad one)."""
    ap = argparse.ArgumentParser(prog="namo-sim", description="namo-bt PyBullet robot process over Zenoh")
    ap.add_argument("--scenario", default="room", help="scenario name (configs/scenarios) or YAML file")
    ap.add_argument("--seed", type=int, default=0)
    add_clock_arguments(ap)
    ap.add_argument("--listen", default=P.DEFAULT_LISTEN, help="Zenoh endpoint to listen on")
    ap.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to (repeatable)")
    ap.add_argument("--mode", choices=["peer", "router"], default="peer")
    ap.add_argument("--robot", default=P.DEFAULT_ROBOT, help="robot id: keys are namo/<robot>/...")
    ap.add_argument("--robot-config", default=None, help="robot.yaml, the spec (default: configs/robot.yaml)")
    ap.add_argument("--truth-config", default=None, metavar="FILE",
                    help="the simulated robot's noise, drift and slip, which only the robot process "
                         "reads (default: configs/robot-truth.yaml; configs/robot-truth-ideal.yaml: "
                         "the exact drive and white-noise localiser)")
    ap.add_argument("--lease-ms", type=int, default=None, help="Zenoh link lease [ms]")
    ap.add_argument("--gui", action="store_true", help="open PyBullet's window (needs a display)")
    ap.add_argument("--images", action="store_true",
                    help="also publish the camera's whole frame, JPEG, on sensors/image at robot.yaml "
                         "camera.image_rate (1 Hz; for namo-mission --record-images)")
    ap.add_argument("--zenoh-config", default=None, metavar="FILE",
                    help="Zenoh JSON5 file (TLS, credentials, access control), e.g. configs/zenoh/secure.json5")
    ap.add_argument("--faults", default=None, metavar="SPEC",
                    help="fault injection for tests: drop=P,dup=P,reorder=P,mute-actions (sim/faults.py)")
    add_wire_arguments(ap)
    a = ap.parse_args(argv)
    if a.wire == "ros2" and a.clock != "realtime":
        ap.error("--wire ros2 needs --clock realtime (lockstep stepping is the namo wire's)")
    if a.wire == "ros2":
        from namo_bt.transport import ros2 as R
        try:
            R.check_domain(a.domain_id)
            R.check_namespace(a.namespace)
        except ValueError as exc:
            ap.error(str(exc))
    if a.seed < 0:
        ap.error("--seed must be >= 0")
    if not (math.isfinite(a.rtf) and 0 < a.rtf <= 1000):
        ap.error("--rtf must be in (0, 1000]")
    try:
        P.prefix(a.robot)
    except ValueError as exc:
        ap.error(str(exc))
    return a
