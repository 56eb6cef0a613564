"""One mission: the robot process, the tree, the tick loop, and the run directory.

:func:`run_mission` starts (or connects to) the robot process, builds the strategy's tree from
``trees/*.xml``, ticks it at 10 Hz of robot time (stepping a lockstep robot one tick at a time,
so a seeded run repeats exactly), and writes the run directory of design section 8:
``report.json``, ``events.jsonl``, ``tree.dot`` (and ``tree.svg`` with Graphviz),
``snapshots.txt``, ``trajectory.png`` and the prior map it planned on.

Ground truth (``truth/**``) is recorded for the report (collisions, the true MO poses in the
picture) by :class:`TruthRecorder`; the tree never sees it, except the oracle baseline.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
import subprocess
import threading
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Callable

import numpy as np
import py_trees
from py_trees.common import Status

from namo_bt import protocol as P
from namo_bt import world as W
from namo_bt.behaviours.context import MissionContext
from namo_bt.behaviours.costs import CostSettings
from namo_bt.behaviours.registry import mission_leaves
from namo_bt.config import ConfigError, load_estimator_config, load_robot_config
from namo_bt.knowledge import Knowledge
from namo_bt.link import LinkError, RobotLink
from namo_bt.planning.grid import load_map
from namo_bt.robot_process import RobotProcess, start_robot_process
from namo_bt import trees

log = logging.getLogger("namo_bt.mission")

#: strategy -> (tree file stem, action uncertainty, blockage uncertainty)
STRATEGIES: dict[str, tuple[str, bool, bool]] = {
    "namounc": ("namounc", True, True),
    "namounc_no_action_unc": ("namounc", False, True),
    "namounc_no_blockage_unc": ("namounc", True, False),
    "priority_bypass": ("priority_bypass", True, True),
    "priority_removal": ("priority_removal", True, True),
    "random_choice": ("random_choice", True, True),
    # the clairvoyant reference: knows every MO's true pose and success rate from the start
    "oracle": ("namounc", True, False),
}
ORACLE_COUNTS = 1e4  # Beta counts that pin the success rate to its true value
EXIT_SUCCESS, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_ROBOT_LOST = 0, 1, 2, 3


@dataclass
class MissionOptions:
    """What to run.

    Args:
        scenario: scenario name or file
        strategy: one of :data:`STRATEGIES`
        seed: scenario draw and executive seed
        out: run directory (default ``runs/<time>-<scenario>-<strategy>``)
        connect: endpoint of a running robot process (None: start one)
        clock: ``lockstep`` or ``realtime``
        rtf: real-time factor in realtime mode
        gui: PyBullet window
        tree: a tree file overriding the strategy's
        quiet: no terminal progress
        state: folder of the learned success rates (None: start from the priors, save nothing)
        zenoh_config: Zenoh JSON5 file of the executive's session (secured transport)
        reset: with ``connect``, load the scenario and seed in the robot process first
            (``sim/reset``: experiment workers reuse one robot process)
    """

    scenario: str = "warehouse-ABE"
    strategy: str = "namounc"
    seed: int = 0
    out: Path | None = None
    connect: str | None = None
    clock: str = "lockstep"
    rtf: float = 1.0
    gui: bool = False
    tree: str | None = None
    quiet: bool = False
    robot_config: str | None = None
    estimator_config: str | None = None
    state: Path | None = None
    zenoh_config: str | None = None
    reset: bool = False


@dataclass
class MissionResult:
    """The outcome, as in ``report.json``."""

    report: dict
    exit_code: int
    out: Path


class TruthRecorder:
    """Records ``truth/mos`` and ``truth/collisions`` for evaluation only (picture, contacts)."""

    def __init__(self, session, robot: str):
        self.lock = threading.Lock()
        self.mos: list = []
        self.collisions: dict = {}
        self.onsets: list[dict] = []
        self._subs = [
            session.declare_subscriber(P.key(P.TRUTH_MOS, robot), self._guard(self._mos)),
            session.declare_subscriber(P.key(P.TRUTH_COLLISIONS, robot), self._guard(self._coll)),
        ]

    @staticmethod
    def _guard(handler):
        def cb(sample):
            try:
                handler(P.decode_json(sample.payload.to_bytes()))
            except (P.DecodeError, KeyError, TypeError, ValueError):
                pass  # evaluation data only: a bad sample is just not recorded
        return cb

    def _mos(self, o: dict) -> None:
        with self.lock:
            self.mos = list(o["mos"])

    def _coll(self, o: dict) -> None:
        with self.lock:
            before = int(self.collisions.get("total", 0))
            self.collisions = {k: v for k, v in o.items() if k not in ("schema", "seq", "stamp")}
            if int(self.collisions.get("total", 0)) > before:
                self.onsets.append({"stamp": float(o["stamp"]), "with": self.collisions.get("in_contact"),
                                    "walls": self.collisions.get("walls"), "mos": self.collisions.get("mos")})

    def contacts(self) -> int:
        """Contact onsets with walls and MOs so far (``total`` of ``truth/collisions``)."""
        with self.lock:
            return int(self.collisions.get("total", 0))


class EventLog:
    """``events.jsonl`` plus the ``mission/events`` publication and the terminal lines."""

    def __init__(self, path: Path, publisher=None, echo: Callable[[str], None] | None = None):
        self.file = open(path, "w", encoding="utf-8")
        self.publisher = publisher
        self.echo = echo
        self.clock: Callable[[], float] = lambda: 0.0

    def __call__(self, kind: str, **fields: Any) -> None:
        event = {"t": round(self.clock(), 3), "event": kind, **fields}
        line = json.dumps(_jsonable(event), allow_nan=False)
        self.file.write(line + "\n")
        self.file.flush()
        if self.publisher is not None:
            try:
                self.publisher.put(line.encode())
            except Exception:  # the live view is best effort; the file is the record
                pass
        if self.echo is not None:
            self.echo(_describe_event(event))

    def close(self) -> None:
        self.file.close()


def _jsonable(x: Any) -> Any:
    """Plain JSON: arrays to lists, inf as the string "inf" (strict JSON has no infinity)."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(x, np.integer):
        return int(x)
    if hasattr(x, "to_list"):
        return _jsonable(x.to_list())
    return x


def _describe_event(e: dict) -> str | None:
    t = f"[t={e['t']:7.2f} s]"
    kind = e["event"]
    if kind == "decision":
        opts = ", ".join(f"{n} [{_fmt(iv[0])}, {_fmt(iv[1])}] U={_fmt(e['utilities'][n])}"
                         for n, iv in e["options"].items())
        return f"{t} decision at MO {e['mo']}: {opts} -> {e['choice']}"
    if kind in ("mo_seen", "blockage", "load", "unload", "stock"):
        rest = ", ".join(f"{k}={_fmt(v)}" for k, v in e.items() if k not in ("t", "event", "node"))
        return f"{t} {kind}: {rest}"
    if kind in ("mission_start", "mission_end"):
        rest = ", ".join(f"{k}={_fmt(v)}" for k, v in e.items() if k not in ("t", "event"))
        return f"{t} {kind}: {rest}"
    return None


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def tree_snapshot(root: py_trees.behaviour.Behaviour) -> list[dict]:
    """Every node, parents before children, with its depth, status and feedback message (the
    ``bt/snapshot`` payload). ``node`` is the full name the parser gave (``mission.leg.x``),
    ``label`` its last part."""
    out: list[dict] = []

    def visit(node, depth: int) -> None:
        out.append({"node": node.name, "label": node.name.rsplit(".", 1)[-1],
                    "type": type(node).__name__, "status": node.status.value,
                    "feedback": node.feedback_message, "depth": depth})
        for child in node.children:
            visit(child, depth + 1)

    visit(root, 0)
    return out


def default_run_dir(scenario: str, strategy: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{Path(scenario).stem}-{strategy}"


def load_bypass_model():
    """The shipped GLR bypass-time model (``namo_bt/models/bypass_glr.json``)."""
    from namo_bt.estimators import bypass
    path = Path(__file__).resolve().parent / "models" / "bypass_glr.json"
    if not path.is_file():
        raise ConfigError(path, "", str(path), "the bypass-time model is missing (run namo-bench collect)")
    return bypass.BypassTimeModel.load(path)


def run_mission(opts: MissionOptions) -> MissionResult:
    """Run one mission to its end; raises :class:`ConfigError` for bad input (exit 2)."""
    if opts.strategy not in STRATEGIES:
        raise ConfigError("--strategy", "strategy", opts.strategy, f"unknown; known: {sorted(STRATEGIES)}")
    tree_name, action_unc, blockage_unc = STRATEGIES[opts.strategy]
    robot_cfg = load_robot_config(opts.robot_config)
    est_cfg = load_estimator_config(opts.estimator_config)
    scenario = W.load_scenario(opts.scenario)
    mission = W.draw_mission(scenario, opts.seed)
    tree_path = trees.resolve_tree_path(opts.tree or tree_name)
    # a bad tree is bad input: find out before any robot process starts
    trees.load_tree(tree_path, trees.node_registry(lambda: 0.0, mission_leaves(context=None)))
    py_trees.blackboard.Blackboard.clear()
    model = load_bypass_model()
    out = Path(opts.out) if opts.out else default_run_dir(opts.scenario, opts.strategy)
    out.mkdir(parents=True, exist_ok=True)
    _, map_yaml = W.write_world_map(mission.world, out / "map")
    static = load_map(map_yaml)
    echo = None if opts.quiet else (lambda line: line and print(line, flush=True))

    proc: RobotProcess | None = None
    if opts.connect is None:
        proc = start_robot_process(str(scenario.source or opts.scenario), opts.seed, clock=opts.clock,
                                   rtf=opts.rtf if opts.clock == "realtime" else None, gui=opts.gui,
                                   log_dir=out)
        endpoint = proc.endpoint
    else:
        endpoint = opts.connect
    link = None
    try:
        try:
            link = RobotLink(endpoint, zenoh_file=opts.zenoh_config)
        except ValueError as exc:  # a bad Zenoh configuration file is bad input
            raise ConfigError(opts.zenoh_config or "", "", opts.zenoh_config, str(exc)) from None
        if opts.connect is not None and opts.reset:
            deadline = time.perf_counter() + 30.0
            while not link.alive and time.perf_counter() < deadline:
                time.sleep(0.02)  # the robot's token before the first request
            link.reset(str(scenario.source or opts.scenario), opts.seed)
        truth = TruthRecorder(link.session, link.robot)
        events = EventLog(out / "events.jsonl",
                          link.session.declare_publisher(P.key(P.MISSION_EVENTS, link.robot)), echo)
        store = None
        if opts.state is not None:
            from namo_bt.state import BeliefStore
            store = BeliefStore(opts.state, report=lambda msg: events("state_set_aside", message=msg))
        knowledge = Knowledge(static, robot_cfg, est_cfg, mission.prior, store=store)
        costs = CostSettings(model, est_cfg.max_attempts, est_cfg.confidence, mission.time_limit,
                             action_unc, blockage_unc)
        emit = _oracle_events(events, lambda: _reveal_truth(ctx, mission)) if opts.strategy == "oracle" else events
        ctx = MissionContext(link, knowledge, np.array(mission.goal), mission.goal_tolerance,
                             robot_cfg, est_cfg, costs, emit, np.random.default_rng([opts.seed, 99]))
        events.clock = lambda: ctx.clock
        registry = trees.node_registry(lambda: ctx.clock, mission_leaves(ctx))
        py_trees.blackboard.Blackboard.clear()
        root = trees.load_tree(tree_path, registry)
        py_trees.blackboard.Blackboard.set("/max_attempts", est_cfg.max_attempts)
        py_trees.blackboard.Blackboard.set("/max_decisions", est_cfg.mission.max_decisions)
        bt = py_trees.trees.BehaviourTree(root)
        (out / "tree.dot").write_text(py_trees.display.dot_tree(root).to_string())
        _render_svg(out / "tree.dot")
        report = _tick_loop(bt, ctx, link, truth, events, opts, mission, out, str(tree_path))
    finally:
        if link is not None:
            try:
                link.close()
            except Exception:  # the robot may be gone already
                pass
        if proc is not None:
            proc.stop()
    code = EXIT_SUCCESS if report["success"] else (
        EXIT_ROBOT_LOST if report["reason"].startswith("robot lost") else EXIT_FAILED)
    return MissionResult(report, code, out)


def _render_svg(dot: Path) -> None:
    exe = shutil.which("dot")
    if exe:
        subprocess.run([exe, "-Tsvg", str(dot), "-o", str(dot.with_suffix(".svg"))], check=False,
                       timeout=60, capture_output=True)


def _tick_loop(bt, ctx: MissionContext, link: RobotLink, truth: TruthRecorder, events: EventLog,
               opts: MissionOptions, mission: W.Mission, out: Path, tree_file: str) -> dict:
    lockstep = opts.clock == "lockstep"
    snap_pub = link.session.declare_publisher(P.key(P.BT_SNAPSHOT, link.robot))
    snapshots = open(out / "snapshots.txt", "w", encoding="utf-8")
    wall0 = time.perf_counter()
    deadline = wall0 + 30.0
    while not link.alive and time.perf_counter() < deadline:
        time.sleep(0.02)  # the robot process's token, before its clock runs
    reason, success = "", False
    start_clock = None
    trajectory: list[tuple[float, float, float]] = []
    last_statuses = None
    ticks = 0
    current = ""
    try:
        while True:
            try:
                if lockstep:
                    link.step(ctx.dt)
                else:
                    time.sleep(ctx.dt / max(opts.rtf, 1e-3))
            except LinkError as exc:
                # no answer from the robot: it died or hangs (a hung one also loses its token
                # at the Zenoh lease); either way the mission cannot go on
                reason = f"robot lost ({exc})"
                break
            sensing = ctx.refresh()
            if not sensing.alive:
                reason = "robot lost"
                break
            if sensing.pose is None:
                if time.perf_counter() > deadline:
                    reason = "robot lost"
                    break
                continue
            if start_clock is None:
                start_clock = sensing.clock
                events("mission_start", scenario=mission.scenario, strategy=opts.strategy,
                       seed=opts.seed, start=list(mission.start), goal=list(mission.goal),
                       tree=tree_file)
            trajectory.append((sensing.clock, sensing.pose.x, sensing.pose.y))
            bt.tick()
            ticks += 1
            statuses = [(n.name, n.status) for n in bt.root.iterate()]
            if statuses != last_statuses:
                last_statuses = statuses
                text = py_trees.display.unicode_tree(bt.root, show_status=True)
                snapshots.write(f"--- tick {ticks}  t={sensing.clock:.2f} s ---\n{text}\n")
                snap = {"stamp": sensing.clock, "tick": ticks, "nodes": tree_snapshot(bt.root)}
                snap_pub.put(json.dumps(_jsonable(snap)).encode())
                running = [n.name for n in bt.root.iterate()
                           if n.status == Status.RUNNING and not n.children]
                if not opts.quiet and running and running[0] != current:
                    current = running[0]
            if not opts.quiet and ticks % 50 == 0:
                print(f"[t={sensing.clock - start_clock:7.2f} s] running: {current}", flush=True)
            if bt.root.status == Status.SUCCESS:
                success, reason = True, "goal reached"
                break
            if bt.root.status == Status.FAILURE:
                reason = _failure_reason(bt.root)
                break
            if sensing.clock - start_clock >= mission.time_limit:
                reason = "time limit"
                break
    finally:
        snapshots.close()
        bt.interrupt()
        try:
            link.stop()
        except Exception:
            pass
    mission_time = (ctx.clock - start_clock) if start_clock is not None else 0.0
    report = {
        "scenario": mission.scenario, "strategy": opts.strategy, "seed": opts.seed,
        "success": success, "reason": reason, "mission_time": round(mission_time, 3),
        "deliberation_time": round(ctx.stats.deliberation_time, 4),
        "distance": round(ctx.stats.distance, 3), "collisions": truth.contacts(),
        "load_attempts": ctx.stats.load_attempts, "decisions": ctx.stats.decisions,
        "contacts": truth.onsets,
        "goal": list(mission.goal), "start": list(mission.start),
        "mos": {str(k): t.to_dict(ctx.estimators.confidence) for k, t in ctx.knowledge.tracks.items()},
        "dropped_messages": {f"{k[0]}:{k[1]}": v for k, v in link.dropped.items()},
        "wall_time": round(time.perf_counter() - wall0, 3), "ticks": ticks,
    }
    events("mission_end", success=success, reason=reason, mission_time=report["mission_time"])
    events.close()
    (out / "report.json").write_text(json.dumps(_jsonable(report), indent=2) + "\n")
    from namo_bt.plots import plot_trajectory
    plot_trajectory(out / "trajectory.png", ctx.knowledge, mission, trajectory, truth, report)
    return report


def _oracle_events(events: Callable[..., None], reveal: Callable[[], None]) -> Callable[..., None]:
    """The oracle's event sink: the truth is revealed right after the first plan.

    The first plan is made as if no MO were there (none is known yet), so the tree drives
    into every blockage on the way and decides there, with the truth (within the same tick
    when an MO is in view from the start)."""
    revealed = []

    def emit(kind: str, **fields: Any) -> None:
        events(kind, **fields)
        if kind == "plan" and not revealed:
            revealed.append(True)
            reveal()

    return emit


def _reveal_truth(ctx: MissionContext, mission: W.Mission) -> None:
    """The oracle baseline only: every MO's true pose and success rate, the whole map explored.

    With near-point intervals, NAMOUnc's tree then takes the minimum expected-time way: the
    reference no executive with partial knowledge beats on expectation.
    """
    from namo_bt.estimators.removal import SuccessBelief
    from namo_bt.knowledge import MoTrack

    k = ctx.knowledge
    for mo in mission.mos:
        p = min(max(mo.success_rate, 1e-3), 1 - 1e-3)
        k.tracks[mo.marker_id] = MoTrack(mo.marker_id, np.array([mo.x, mo.y]), np.eye(2) * 1e-6,
                                         SuccessBelief(p * ORACLE_COUNTS, (1 - p) * ORACLE_COUNTS),
                                         last_seen=ctx.clock)
    k.explored.explored[:] = True
    ctx.emit("oracle", mos=[m.marker_id for m in mission.mos])


def _failure_reason(root) -> str:
    """The feedback of the deepest failed leaf, as the reason of a failed mission."""
    failed = [n for n in root.iterate() if n.status == Status.FAILURE and not n.children]
    if failed:
        return f"{failed[-1].name}: {failed[-1].feedback_message}"
    return "tree failed"
