"""One mission: the robot process, the tree, the tick loop, and the run directory.

:func:`run_mission` starts (or connects to) the robot process, builds the strategy's tree from
``trees/*.xml``, ticks it at 10 Hz of robot time (stepping a lockstep robot one tick at a time,
so a seeded run repeats exactly), and writes the run directory of design section 8:
``report.json``, ``events.jsonl``, ``tree.dot`` (and ``tree.svg`` with Graphviz),
``snapshots.txt``, ``trajectory.png``, ``tree.btlog`` (Groot2's replay, :mod:`namo_bt.observe.btlog`),
``tree.html`` (:mod:`namo_bt.observe.tree_html`), ``mission.mcap`` (a rosbag2 bag,
:mod:`namo_bt.observe.bag`; not with ``record`` off) and the prior map it planned on. With
``groot`` set, Groot2 watches the tree live (:mod:`namo_bt.observe.groot2`); with ``foxglove``
set, Foxglove watches the bag's channels live (:mod:`namo_bt.observe.foxglove_live`).

The run is three parts: :func:`run_mission` (inputs, robot process, link), :class:`TickLoop`
(stepping the robot clock, sensing, ticking) and :mod:`namo_bt.observe.recording` (events, snapshots,
ground truth, the report). Ground truth (``truth/**``) is recorded for evaluation only; the tree
never sees it, except the informed reference's ``RevealTruth`` step, which is given the scenario's MOs.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Callable

import numpy as np
import py_trees
from py_trees.common import Status

from namo_bt.transport import protocol as P
from namo_bt import world as W
from namo_bt.behaviours.context import MissionContext
from namo_bt.pricing.costs import CostSettings
from namo_bt.pricing.drive_model import load_drive_model
from namo_bt.behaviours.registry import mission_leaves
from namo_bt.observe.bag import BAG_FILE, MissionRecorder
from namo_bt.observe.bag import warm_up as warm_up_recording
from namo_bt.observe.btlog import BtLogWriter
from namo_bt.config import ConfigError, load_estimator_config, load_robot_config
from namo_bt.observe.console import Console
from namo_bt.observe.dumps import write_tree_dot
from namo_bt.observe.groot2 import Groot2Server, StatusTrack, UidTree
from namo_bt.failures import EXIT_FAILED, EXIT_ROBOT_LOST, Failure  # noqa: F401  (namo_bt.mission.EXIT_*)
from namo_bt.knowledge import Knowledge
from namo_bt.perception import Perception
from namo_bt.transport.link import AuthorityError, LinkError, RobotLink, Sensing, SteppedLink
from namo_bt.transport.namo_wire import namo_link
from namo_bt.planning.grid import load_map
from namo_bt.observe.recording import EventLog, ReportBuilder, SnapshotLog, TruthRecorder, jsonable
from namo_bt.robot_process import RobotProcess, start_robot_process
from namo_bt.belief_store import UNSAVED_FILE, BeliefStore
from namo_bt import interrupts, trees

log = logging.getLogger("namo_bt.mission")

#: strategy -> (tree file stem, action uncertainty, blockage uncertainty)
STRATEGIES: dict[str, tuple[str, bool, bool]] = {
    "namounc": ("namounc", True, True),
    "namounc_no_action_unc": ("namounc", False, True),
    "namounc_no_blockage_unc": ("namounc", True, False),
    # expected time with recourse (pricing/recourse_costs.py), and its two ablations
    "namounc_expected": ("namounc_expected", True, True),
    "namounc_expected_no_action_unc": ("namounc_expected", False, True),
    "namounc_expected_no_blockage_unc": ("namounc_expected", True, False),
    "priority_bypass": ("priority_bypass", True, True),
    "priority_removal": ("priority_removal", True, True),
    "random_choice": ("random_choice", True, True),
    # the cost model told the truth (was "oracle"): its tree reveals every MO's true pose and SR
    "informed": ("informed", True, False),
    # visibility-aware NAMO (Muguira-Iturralde et al. 2023), the paper's fourth baseline: its own tree
    "lamb": ("lamb", True, True),
}
TOKEN_TIMEOUT = 30.0  # [s, wall clock] for the robot's liveliness token and first pose
EXIT_SUCCESS, EXIT_BAD_INPUT = 0, 2  # a failed mission exits by its code: failures.EXIT_FAILED, EXIT_ROBOT_LOST
COMMAND_RATE = 20.0  # [Hz robot clock] a realtime robot's command, sent whatever the tree does
COMMAND_HOLD = 0.3  # [s robot clock] a command the tree has not set again for this long is sent as zero
INTERRUPTED = "interrupted"  # the reason of a mission that Ctrl-C or SIGTERM ended


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM (``signum``): raised by the signal handlers of ``namo-mission``, and
    again by :func:`run_mission` once the run directory of the interrupted mission is written
    (``result``), so that a caller running many missions (``namo-bench``) stops as before."""

    def __init__(self, signum: int = signal.SIGINT, result: MissionResult | None = None):
        super().__init__(signum)
        self.signum = int(signum)
        self.result = result

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a process the signal ended: 130, 143."""
        return 128 + self.signum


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
        forced: decision number (from 0) -> the option Decide takes there instead of its rule
            (``namo-bench calibration`` executes every option of a decision this way)
        take_over: claim the robot even when another executive holds it (``--take-over``)
        groot: serve Groot2 on this port (REP) and the next (PUB); None: no server
        groot_address: the interface the Groot2 ports bind
        wire: ``namo`` (this project's keys) or ``ros2`` (rmw_zenoh's: a ROS 2 robot;
            realtime clock only, :mod:`namo_bt.transport.ros2_wire`)
        domain_id: ROS_DOMAIN_ID of the ros2 wire
        namespace: the robot's ROS namespace on the ros2 wire
        command_rate: on a realtime robot, the rate the base's latest command is sent at,
            whatever the tree is doing [Hz, robot clock]; 0: sent by the tree as it ticks
            (a lockstep robot always gets one a step)
        record: write ``mission.mcap`` into the run directory (``--no-record``: off)
        foxglove: serve the bag's channels live over the Foxglove WebSocket protocol on this
            port (0: any free one); None: no server
        foxglove_address: the interface the Foxglove server binds
        record_images: record the camera's whole image too (``--record-images``): the robot
            process this mission starts publishes it (``namo-sim --images``); one it connects
            to must have been started so
    """

    scenario: str = "warehouse-ABE"
    strategy: str = "namounc"
    seed: int = 0
    out: Path | None = None
    connect: str | None = None
    clock: str = "lockstep"
    rtf: float = 1.0
    command_rate: float = COMMAND_RATE
    gui: bool = False
    tree: str | None = None
    quiet: bool = False
    robot_config: str | None = None
    truth_config: str | None = None  # handed to the robot process this mission starts, never read here
    estimator_config: str | None = None
    state: Path | None = None
    zenoh_config: str | None = None
    reset: bool = False
    forced: dict[int, str] | None = None
    take_over: bool = False
    groot: int | None = None
    groot_address: str = "127.0.0.1"
    wire: str = "namo"
    domain_id: int = 0
    namespace: str = ""
    record: bool = True
    foxglove: int | None = None
    foxglove_address: str = "127.0.0.1"
    record_images: bool = False


@dataclass
class MissionResult:
    """The outcome, as in ``report.json``."""

    report: dict
    exit_code: int
    out: Path


def default_run_dir(scenario: str, strategy: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{Path(scenario).stem}-{strategy}"


#: the bypass-time model last loaded, by (file, mtime, size): a worker's missions share it
_MODEL_CACHE: dict[tuple, object] = {}


def load_bypass_model():
    """The shipped GLR bypass-time model (``namo_bt/models/bypass_glr.json``).

    Loading refits the GP with its saved hyperparameters (a Cholesky factor of the training
    set, about 0.1 s); the fitted model is kept for the next mission of this process, while the
    file is unchanged (its ``predict`` changes nothing in it)."""
    from namo_bt.estimators import bypass
    path = Path(__file__).resolve().parent / "models" / "bypass_glr.json"
    if not path.is_file():
        raise ConfigError(path, "", str(path), "the bypass-time model is missing (run namo-bench collect)")
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    model = _MODEL_CACHE.get(key)
    if model is None:
        model = bypass.BypassTimeModel.load(path)
        _MODEL_CACHE.clear()
        _MODEL_CACHE[key] = model
    return model


def run_mission(opts: MissionOptions) -> MissionResult:
    """Run one mission to its end; raises :class:`ConfigError` for bad input (exit 2).

    A signal (:class:`Interrupted`) during the start-up, before the tick loop runs, writes
    ``report.json`` too (reason ``interrupted``, ``started`` false) and raises again with it."""
    out = Path(opts.out) if opts.out else default_run_dir(opts.scenario, opts.strategy)
    try:
        return _run_mission(opts, out)
    except Interrupted as exc:
        if exc.result is not None:  # the tick loop's: its run directory is written
            raise
        raise Interrupted(exc.signum, _interrupted_at_start(opts, out, exc.signum)) from None


def _interrupted_at_start(opts: MissionOptions, out: Path, signum: int) -> MissionResult | None:
    """The report of a mission a signal ended before its first tick (None when even the run
    directory cannot be written: the console line says the signal anyway)."""
    report = {"scenario": opts.scenario, "strategy": opts.strategy, "seed": opts.seed, "success": False,
              "reason": INTERRUPTED, "failure": Failure.INTERRUPTED.value, "mission_time": 0.0,
              "started": False, "signal": signal.Signals(signum).name}
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    except OSError as exc:
        log.warning("the report of the interrupted start-up: %s", exc)
        return None
    return MissionResult(report, 128 + signum, out)


def _run_mission(opts: MissionOptions, out: Path) -> MissionResult:
    """:func:`run_mission`'s body, into the run directory ``out``."""
    if opts.strategy not in STRATEGIES:
        raise ConfigError("--strategy", "strategy", opts.strategy, f"unknown; known: {sorted(STRATEGIES)}")
    tree_name, action_unc, blockage_unc = STRATEGIES[opts.strategy]
    if opts.wire not in ("namo", "ros2"):
        raise ConfigError("--wire", "wire", opts.wire, "unknown; known: namo, ros2")
    if opts.wire == "ros2" and opts.clock != "realtime":
        raise ConfigError("--clock", "clock", opts.clock, "the ros2 wire runs on the robot's own "
                          "clock: use --clock realtime (lockstep is the namo wire's)")
    if opts.record_images and not opts.record and opts.foxglove is None:
        raise ConfigError("--record-images", "", "--no-record", "no bag and no --foxglove: the images "
                          "would go nowhere")
    if opts.wire == "ros2" and opts.reset:
        raise ConfigError("--wire", "wire", opts.wire, "a ROS 2 robot cannot be reset (sim/reset is the namo wire's)")
    robot_cfg = load_robot_config(opts.robot_config)
    est_cfg = load_estimator_config(opts.estimator_config)
    scenario = W.load_scenario(opts.scenario)
    world = W.load_world(scenario.world)  # by the scenario's reference: a world file of its own too
    mission = W.draw_mission(scenario, opts.seed, world)
    tree_path = trees.resolve_tree_path(opts.tree or tree_name)
    # a bad tree is bad input: find out before any robot process starts
    trees.load_tree(tree_path, trees.node_registry(lambda: 0.0, mission_leaves(context=None)))
    py_trees.blackboard.Blackboard.clear()
    model = load_bypass_model()
    drive = load_drive_model()  # what was measured of the loaded drive; ConfigError -> exit 2
    try:  # the first writes into the run directory, before any robot process starts
        out.mkdir(parents=True, exist_ok=True)
        _, map_yaml = W.write_world_map(world, out / "map")
    except OSError as exc:
        raise ConfigError("--out", "", str(out), f"cannot write the run directory: {exc.strerror}") from None
    static = load_map(map_yaml)
    groot = None
    if opts.groot is not None:  # a port in use is bad input: found before any robot process starts
        try:
            groot = Groot2Server(opts.groot, opts.groot_address)
        except OSError as exc:
            raise ConfigError("--groot", "", opts.groot, str(exc)) from None
    live = None
    if opts.foxglove is not None:  # the same: a port in use is bad input, found before the robot starts
        from namo_bt.observe.foxglove_live import LiveServer
        try:
            live = LiveServer(opts.foxglove, opts.foxglove_address, images=opts.record_images)
        except (OSError, RuntimeError) as exc:
            if groot is not None:
                groot.close()
            raise ConfigError("--foxglove", "", opts.foxglove, str(exc)) from None
        if not opts.quiet:
            print(f"namo-mission: Foxglove live on ws://{live.host}:{live.port} "
                  "(Foxglove: Open connection, Foxglove WebSocket)", flush=True)
    costs = CostSettings(model, est_cfg.max_attempts, est_cfg.confidence, mission.time_limit,
                         action_unc, blockage_unc,
                         criterion="expected" if tree_name == "namounc_expected" else "laplace", drive=drive)

    if opts.record or live is not None:  # the bag's codec loads while the robot process starts
        warm_up_recording()
    proc: RobotProcess | None = None
    if opts.connect is None:
        proc = start_robot_process(str(scenario.source or opts.scenario), opts.seed, clock=opts.clock,
                                   rtf=opts.rtf if opts.clock == "realtime" else None, gui=opts.gui,
                                   log_dir=out, robot_config=opts.robot_config,
                                   truth_config=opts.truth_config,
                                   extra_args=_wire_args(opts) + (["--images"] if opts.record_images else []))
    for warning in proc.startup_warnings() if proc is not None else []:
        print(warning, file=sys.stderr, flush=True)  # e.g. --gui without a display: said here too
    if opts.gui and proc is None:
        print("namo-mission: warning: --gui has no effect with --connect: the robot process "
              "elsewhere decides whether it shows a window", file=sys.stderr, flush=True)
    if opts.truth_config is not None and proc is None:
        print("namo-mission: warning: --truth-config has no effect with --connect: the robot "
              "process elsewhere simulates its own truth", file=sys.stderr, flush=True)
    endpoint = proc.endpoint if proc is not None else str(opts.connect)
    link = None
    try:
        try:
            link = _open_link(opts, endpoint)
        except ValueError as exc:  # a bad Zenoh configuration file is bad input
            raise ConfigError(opts.zenoh_config or "", "", opts.zenoh_config, str(exc)) from None
        # A robot process of its own is reset too in lockstep: the sensing of stamp 0 is
        # published by a reset, and at start-up no one is subscribed yet; so the mission of a
        # seed is the same whether it starts its robot process or an experiment's worker reuses one.
        own_lockstep = proc is not None and opts.clock == "lockstep" and opts.wire == "namo"
        if (opts.connect is not None and opts.reset) or own_lockstep:
            link.wait_alive(TOKEN_TIMEOUT)  # the robot's token before the first request
            link.reset(str(scenario.source or opts.scenario), opts.seed)
        report = _run_tree(link, opts, mission, static, robot_cfg, est_cfg, costs, tree_path, out,
                           groot, live)
    finally:
        if groot is not None:
            groot.close()
        if live is not None:  # the recorder stopped it; not when the mission never ran
            live.close()
        if link is not None:
            try:
                link.close()
            except LinkError as exc:  # the robot may be gone already
                log.info("closing the robot link: %s", exc)
        if proc is not None:
            proc.stop()
    code = EXIT_SUCCESS if report["success"] else Failure(report["failure"] or Failure.TREE_FAILED).exit_code
    return MissionResult(report, code, out)


def _wire_args(opts: MissionOptions) -> list[str]:
    """The robot process's flags of the wire (none for the namo wire)."""
    if opts.wire == "namo":
        return []
    return ["--wire", opts.wire, "--domain-id", str(opts.domain_id), "--namespace", opts.namespace]


def _open_link(opts: MissionOptions, endpoint: str) -> RobotLink:
    """The link over the wire: :func:`namo_link` on namo, :func:`ros2_link` on ros2 (no claim:
    ROS 2 has no leases; ``--take-over`` has nothing to take)."""
    if opts.wire == "namo":
        return namo_link(endpoint, zenoh_file=opts.zenoh_config, take_over=opts.take_over)
    from namo_bt.transport import ros2
    from namo_bt.transport.ros2_wire import ros2_link
    try:
        ros2.check_domain(opts.domain_id)
        ros2.check_namespace(opts.namespace)
        ros2.typestore()
    except ValueError as exc:
        raise ConfigError("--domain-id/--namespace", "", f"{opts.domain_id} {opts.namespace!r}", str(exc)) from None
    except RuntimeError as exc:  # rosbags missing
        raise ConfigError("--wire", "wire", opts.wire, str(exc)) from None
    return ros2_link(endpoint, domain_id=opts.domain_id, namespace=opts.namespace, zenoh_file=opts.zenoh_config)


@dataclass
class _Run:
    """What the tick loop leaves for the run directory."""

    report: dict
    knowledge: Knowledge
    trajectory: list
    interrupted: int | None  # the signal that ended the mission, None if it ended by itself
    track: StatusTrack  # the tree's status changes, for tree.html


def _run_tree(link: RobotLink, opts: MissionOptions, mission: W.Mission, static, robot_cfg,
              est_cfg, costs: CostSettings, tree_path: Path, out: Path,
              groot: Groot2Server | None = None, live=None) -> dict:
    """Build the context and the tree, tick it to the end, write the run directory. An
    interrupted mission has its run directory written too, then :class:`Interrupted` is
    raised again. The bag (and the live server) are closed on every path."""
    recorder = None
    if opts.record or live is not None:
        recorder = MissionRecorder(out / BAG_FILE if opts.record else None, live,
                                   warn=lambda line: print(line, file=sys.stderr, flush=True),
                                   images=opts.record_images)
    try:
        return _record_run(link, opts, mission, static, robot_cfg, est_cfg, costs, tree_path, out,
                           groot, recorder)
    finally:
        if recorder is not None:
            recorder.close()


def _record_run(link: RobotLink, opts: MissionOptions, mission: W.Mission, static, robot_cfg,
                est_cfg, costs: CostSettings, tree_path: Path, out: Path,
                groot: Groot2Server | None, recorder: MissionRecorder | None) -> dict:
    """:func:`_run_tree` with its recorder (None: nothing recorded)."""
    console = None if opts.quiet else Console(lambda line: print(line, flush=True))
    builder = ReportBuilder()
    truth = TruthRecorder(link.session, link.robot, link.sensing_key)
    events_pub = link.session.declare_publisher(P.key(P.MISSION_EVENTS, link.robot))
    snap_pub = link.session.declare_publisher(P.key(P.BT_SNAPSHOT, link.robot))
    with EventLog(out / "events.jsonl", builder, events_pub, console) as events, \
            SnapshotLog(out / "snapshots.txt", snap_pub, trees.main_tree_id(tree_path)) as snapshots:
        if recorder is not None:
            events.listeners.append(recorder.event)
        store = _open_store(opts.state, events)
        try:
            run = _tick_tree(link, opts, mission, static, robot_cfg, est_cfg, costs, tree_path, out,
                             builder, truth, events, snapshots, store, console, groot, recorder)
        finally:
            # every attempt of the mission is in the database or in the run directory
            summary = store.close(out / UNSAVED_FILE) if store is not None else None
        report = run.report
        if store is not None:
            report["belief_store"] = summary
        events("mission_end", success=report["success"], reason=report["reason"], failure=report["failure"],
               mission_time=report["mission_time"])
    (out / "report.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    from namo_bt.observe.plots import plot_trajectory
    events_written = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    plot_trajectory(out / "trajectory.png", run.knowledge, mission, run.trajectory, truth, report,
                    events_written)
    from namo_bt.observe.tree_html import write_tree_html
    write_tree_html(out / "tree.html", run.track, report, events_written)
    if run.interrupted is not None:
        raise Interrupted(run.interrupted, MissionResult(report, 128 + run.interrupted, out))
    return report


def _open_store(state: Path | None, events: EventLog) -> BeliefStore | None:
    """The learned counts in ``state`` (None: the priors, nothing saved). Each of its problems
    is an event and a warning line, whatever ``--quiet`` says: counts are at stake."""
    if state is None:
        return None

    def problem(kind: str, message: str) -> None:
        print(f"namo-mission: warning: {message}", file=sys.stderr, flush=True)
        events(kind, message=message)

    store = BeliefStore(state, report=problem)
    learned = store.learned()
    if learned:  # they change this mission's intervals: say so, and how to start without them
        counts = ", ".join(f"{key.replace('marker:', 'MO ').replace('class:', 'class ')} Beta({a:g}, {b:g}) after {n} attempts"
                           for key, a, b, n in learned)
        print(f"namo-mission: learned success rates from {store.path}: {counts} "
              "(--fresh starts from the scenario's priors)", flush=True)
    return store


def _tick_tree(link: RobotLink, opts: MissionOptions, mission: W.Mission, static, robot_cfg,
               est_cfg, costs: CostSettings, tree_path: Path, out: Path, builder: ReportBuilder,
               truth: TruthRecorder, events: EventLog, snapshots: SnapshotLog,
               store: BeliefStore | None, console: Console | None,
               groot: Groot2Server | None = None, recorder: MissionRecorder | None = None) -> _Run:
    """Build the context and the tree, tick it until the mission ends, and make the report."""
    knowledge = Knowledge(static, robot_cfg, est_cfg, mission.prior, store=store)
    ctx = MissionContext(link, knowledge, np.array(mission.goal), mission.goal_tolerance,
                         robot_cfg, est_cfg, costs, events, np.random.default_rng([opts.seed, 99]),
                         truth=mission.mos if opts.strategy == "informed" else None)
    events.clock = lambda: ctx.clock
    py_trees.blackboard.Blackboard.clear()
    registry = trees.node_registry(lambda: ctx.clock, mission_leaves(ctx))
    # one read of the file: the tree built and the tree Groot2 and tree.btlog show are the
    # elements that were checked (a file swapped in meanwhile is never built)
    checked = trees.check_tree_file(tree_path, registry)
    root = trees.build_tree(tree_path, checked, registry)
    uids = UidTree(checked, root, trees.tree_nodes_model(registry))
    py_trees.blackboard.Blackboard.set("/max_attempts", est_cfg.max_attempts)
    py_trees.blackboard.Blackboard.set("/max_decisions", est_cfg.mission.max_decisions)
    py_trees.blackboard.Blackboard.set("/forced_choices", {str(k): v for k, v in (opts.forced or {}).items()})
    bt = py_trees.trees.BehaviourTree(root)
    write_tree_dot(root, trees.main_tree_id(tree_path), out / "tree.dot",
                   say=lambda line: None if console is None else print(line, file=sys.stderr, flush=True))
    # the statuses after every tick, on the robot clock: tree.btlog, tree.html, Groot2
    track = StatusTrack(uids, lambda: ctx.clock)
    bt.add_post_tick_handler(track)
    if recorder is not None:  # the map, MOs and explored area, the nodes' names, the truth
        recorder.attach(knowledge, [n.name or n.node.name for n in uids.nodes], truth)
        track.sinks.append(recorder.status)
    if opts.clock == "realtime" and opts.command_rate > 0:
        link.start_controller(1.0 / (opts.command_rate * opts.rtf), COMMAND_HOLD / opts.rtf)
    loop = TickLoop(bt, ctx, link, Perception(knowledge, robot_cfg.sensing.max_pose_age, events),
                    snapshots, builder, lockstep=opts.clock == "lockstep",
                    rtf=opts.rtf, time_limit=mission.time_limit, console=console, groot=groot,
                    recorder=recorder, grace=robot_cfg.link.grace)
    wall0 = time.perf_counter()
    with BtLogWriter(out / "tree.btlog", uids.xml) as btlog:
        track.sinks.append(btlog)
        if groot is not None:
            groot.clock = lambda: ctx.clock
            groot.serve(track)
        loop.run(on_start=lambda: events("mission_start", scenario=mission.scenario,
                                         strategy=opts.strategy, seed=opts.seed,
                                         start=list(mission.start), goal=list(mission.goal),
                                         tree=str(tree_path)))
    # a lost robot publishes no more truth: the report is not held up for it (the kill of a
    # realtime robot between its pose and its truth of one stamp cost a whole wait)
    if loop.failure not in (Failure.ROBOT_LOST, Failure.LINK_LOST) and not truth.wait_for(ctx.clock):
        log.info("no truth/pose of the mission's end (%.2f s) within 1 s: the report's truth is older", ctx.clock)
    report = {
        "scenario": mission.scenario, "strategy": opts.strategy, "seed": opts.seed,
        "success": loop.success, "reason": loop.reason,
        "failure": None if loop.failure is None else loop.failure.value,
        "mission_time": round(loop.mission_time, 3),
        "deliberation_time": round(ctx.deliberation_time, 4),
        "distance": round(builder.distance, 3),
        "true_distance": None if truth.true_distance is None else round(truth.true_distance, 3),
        "collisions": truth.contacts(), "near_misses": truth.near_misses(),
        "localisation": truth.localisation,
        "load_attempts": builder.load_attempts, "decisions": builder.decisions,
        "contacts": builder.contacts(truth.onsets),
        "goal": list(mission.goal), "start": list(mission.start),
        "final_pose": loop.final_pose,
        "mos": {str(k): t.to_dict(ctx.estimators.confidence) for k, t in knowledge.tracks.items()},
        "true_mos_at_start": truth.first_mos,
        "dropped_messages": {**link.drop_report(), **truth.drop_report()},
        "wall_time": round(time.perf_counter() - wall0, 3), "ticks": loop.ticks,
    }
    if loop.outages:  # the link's outages ridden through [s, wall clock]; absent without any
        report["outages"] = [round(o, 3) for o in loop.outages]
    if groot is not None:
        report["groot"] = {"requests": groot.requests, "errors": groot.errors}
    return _Run(report, knowledge, loop.trajectory, loop.interrupted, track)


class TickLoop:
    """Steps the robot clock, takes the tick's sensing, ticks the tree, until the tree ends,
    the time limit passes or the robot is lost.

    Args:
        bt: the tree
        ctx: the mission context (the leaves' resources; its link senses for them)
        link: the robot link the loop steps and watches (the context's own)
        perception: keeps the context's world model current from each tick's sensing
        snapshots: where changed trees are recorded
        report: the report builder (poses for the distance)
        lockstep: step a lockstep robot one tick at a time (else sleep a tick of wall time)
        rtf: real-time factor of a realtime robot
        time_limit: robot-clock mission time limit [s]
        console: where the running leaf is said (None: quiet)
        groot: the Groot2 server, polled once a tick without blocking (None: none)
        recorder: given what each tick saw and commanded (None: nothing recorded)
        grace: how long the link may be down before the mission fails, "link lost"
            (``robot.yaml`` ``link.grace`` [s robot clock; wall clock in lockstep]; 0: the
            robot's token going ends the mission at once, "robot lost")
    """

    PROGRESS_EVERY = 50  # ticks between progress lines
    REJOIN_RETRY = 0.1  # [s wall] between two re-claims of a robot whose token is back but which did not answer
    FRESH_POSE_WAIT = 1.0  # [s wall] after an outage, for a realtime robot's first pose since
    LOST_WAIT = 1.0  # [s wall] a step unanswered as its connection closed: the token's loss follows in ms

    def __init__(self, bt, ctx: MissionContext, link: SteppedLink, perception: Perception,
                 snapshots: SnapshotLog, report: ReportBuilder, *, lockstep: bool, rtf: float, time_limit: float, console: Console | None = None,
                 groot: Groot2Server | None = None, recorder: MissionRecorder | None = None,
                 grace: float = 0.0):
        self.bt, self.ctx, self.snapshots, self.report = bt, ctx, snapshots, report
        self.recorder = recorder
        self.grace = float(grace)
        self.outages: list[float] = []  # the outages ridden through [s, wall clock]
        self.link = link
        self.perception = perception
        self.groot = groot
        self.lockstep, self.rtf, self.time_limit, self.console = lockstep, rtf, time_limit, console
        self.success, self.reason = False, ""
        self.failure: Failure | None = None  # the code of the reason (None: the goal was reached)
        self.interrupted: int | None = None  # the signal that ended the mission
        self.start_clock: float | None = None
        self.first_clock: float | None = None  # robot clock at the first tick, pose or not
        self.trajectory: list[tuple[float, float, float]] = []
        self.ticks = 0
        #: the pose estimate the last tick ticked on: ``{stamp [s], x [m], y [m], theta [rad]}``
        self.final_pose: dict | None = None

    @property
    def mission_time(self) -> float:
        """Robot time since the first pose [s]."""
        return self.ctx.clock - self.start_clock if self.start_clock is not None else 0.0

    def _end(self, code: Failure, reason: str) -> str:
        """``reason``, the mission's end, with its code kept in :attr:`failure`."""
        self.failure = code
        return reason

    def advance(self) -> str:
        """Let one tick of robot time pass; a reason when the robot is lost, else ""."""
        try:
            if self.lockstep:
                self.link.step(self.ctx.dt)
            else:
                time.sleep(self.ctx.dt / max(self.rtf, 1e-3))
        except AuthorityError as exc:  # a lockstep robot taken over refuses this executive's steps
            return self._end(Failure.TAKEN_OVER, f"commands refused ({exc})")
        except LinkError as exc:
            if self._rides_out() and self.link.wait_lost(self.LOST_WAIT):
                return ""  # the token went during the step: the loop rides the outage out, then steps again
            # no answer from the robot: it died or hangs (a hung one also loses its token
            # at the Zenoh lease); either way the mission cannot go on
            return self._end(Failure.ROBOT_LOST, f"robot lost ({exc})")
        return ""

    def _rides_out(self) -> bool:
        """Whether a lost token is an outage to wait for (a grace, a wire that can rejoin)."""
        return self.grace > 0 and self.link.can_rejoin

    def ride_out(self) -> str:
        """The robot's liveliness token went: "" once the link is back (the robot re-claimed,
        the mission goes on), else why the mission ends.

        A robot seen to die is "robot lost" at once (:meth:`RobotLink.dead`). Otherwise this is
        an outage: the executive stops commanding (the robot's watchdog has stopped the base
        already), the tree is not ticked (its sensing would be stale and its commands would
        not arrive), and the link gets up to the grace to come back, counted from the moment
        the token went: on the robot clock in realtime (the wall clock times the real-time
        factor), on the wall clock in lockstep (the robot clock stops with the link)."""
        link = self.link
        if not self._rides_out() or not link.lost:  # no grace; or a token that never came
            return self._end(Failure.ROBOT_LOST, "robot lost")
        dead = link.dead()
        if dead:
            return self._end(Failure.ROBOT_LOST, f"robot lost ({dead})")
        wall_grace = self.grace if self.lockstep else self.grace / max(self.rtf, 1e-3)
        clock_down = link.clock()  # the robot clock as last heard
        self.ctx.emit("link_down", grace=self.grace,
                      waiting="the robot's liveliness token went: commands stopped, waiting for the link")
        try:
            link.stop()  # nothing more on the last command (the controller's too)
        except LinkError as exc:
            log.debug("stop at link down: %s", exc)
        while True:
            left = wall_grace - link.down_for()
            if left <= 0 or not link.wait_back(left):
                break
            try:
                outage = link.rejoin(timeout=max(0.2, wall_grace - link.down_for()))
            except AuthorityError as exc:  # the lease lapsed and another executive holds the robot
                return self._end(Failure.TAKEN_OVER, f"commands refused ({exc})")
            except LinkError as exc:
                if link.dead():
                    return self._end(Failure.ROBOT_LOST, f"robot lost ({link.dead()})")
                log.info("re-claim after the outage: %s (trying again within the grace)", exc)
                time.sleep(self.REJOIN_RETRY)
                continue
            self.outages.append(outage)
            if not self.lockstep:  # the robot clock ran on: the next tick's pose must not look an outage old
                link.wait_pose_after(self.ctx.clock, self.FRESH_POSE_WAIT)
            # the robot time the tree stood paused (realtime; 0 in lockstep): it counts towards
            # the mission's time limit (the robot clock ran), not towards the stuck timers
            paused = max(0.0, link.clock() - clock_down)
            self.ctx.paused += paused
            self.ctx.emit("link_up", outage=round(outage, 3), paused=round(paused, 3), grace=self.grace)
            return ""
        dead = link.dead()
        if dead:
            return self._end(Failure.ROBOT_LOST, f"robot lost ({dead})")
        return self._end(Failure.LINK_LOST, f"link lost for {self.grace:.1f} s (robot unreachable)")

    def tick(self, sensing: Sensing) -> None:
        """Tick the tree once on this tick's sensing (with a pose) and record what changed."""
        assert sensing.pose is not None
        self.trajectory.append((sensing.clock, sensing.pose.x, sensing.pose.y))
        self.report.pose(sensing.pose.x, sensing.pose.y)
        self.bt.tick()
        self.ticks += 1
        p = sensing.pose
        self.final_pose = {"stamp": p.stamp, "x": p.x, "y": p.y, "theta": p.theta}
        if self.recorder is not None:  # only copies and queues: the writer thread encodes
            self.recorder.tick(sensing.clock, p, sensing.scan, getattr(self.link, "command", None),
                               self.report.distance, sensing.images)
        if self.snapshots.record(self.bt.root, self.ticks, sensing.clock, self.mission_time):
            self.report.phase(sensing.clock, self.snapshots.running.rsplit(".", 1)[-1])
        if self.console is not None and self.ticks % self.PROGRESS_EVERY == 0:
            running = self.snapshots.running
            self.console.running(sensing.clock, self.snapshots.labels.get(running, running))

    def authority(self, sensing: Sensing) -> str:
        """Why the mission cannot go on with this robot ("" while it can): a second publisher
        on a robot key, or the robot no longer taking this executive's commands."""
        if sensing.conflict:
            return self._end(Failure.CONFLICTING_SENSING,
                             f"conflicting sensing ({sensing.conflict}: messages the claimed robot did not sign)")
        if sensing.refused:
            return self._end(Failure.TAKEN_OVER, f"commands refused ({sensing.refused})")
        return ""

    def sensing_lost(self, sensing: Sensing) -> str:
        """"sensing lost (...)" once the pose or the scan is older than ``sensing.lost_after``
        on the robot clock (counted from the first tick before the first message), else ""."""
        limit = self.ctx.robot.sensing.lost_after
        assert self.first_clock is not None
        for name, msg in ((P.POSE, sensing.pose), (P.SCAN, sensing.scan)):
            age = sensing.clock - (msg.stamp if msg is not None else self.first_clock)
            if age > limit:
                return self._end(Failure.SENSING_LOST, f"sensing lost (no {name} for {age:.1f} s, "
                                 f"limit {limit:.1f} s; the robot is alive)")
        return ""

    def outcome(self) -> str:
        """Why the mission ends after this tick ("" while it goes on)."""
        status = self.bt.root.status
        if status == Status.SUCCESS:
            self.success = True
            return "goal reached"
        if status == Status.FAILURE:
            return self._end(*_failure_reason(self.bt.root))
        if self.mission_time >= self.time_limit:
            return self._end(Failure.TIME_LIMIT, "time limit")
        return ""

    def run(self, on_start: Callable[[], None]) -> None:
        """Tick until the mission ends; the robot is stopped and the tree interrupted after.
        Ctrl-C or SIGTERM (a ``KeyboardInterrupt``) ends it with reason ``interrupted`` and
        the signal in :attr:`interrupted`."""
        deadline = time.perf_counter() + TOKEN_TIMEOUT
        self.link.wait_alive(TOKEN_TIMEOUT)  # the robot process's token, before its clock runs
        try:
            while not self.reason:
                interrupts.raise_pending()  # a signal of the last tick, raised between two ticks
                with interrupts.deferred():  # a signal now is only recorded (namo_bt.interrupts)
                    self.reason = self.advance()
                    if self.reason:
                        break
                    sensing = self.ctx.refresh()
                    if self.first_clock is None:
                        self.first_clock = sensing.clock
                    if not sensing.alive:
                        self.reason = self.ride_out()
                        continue  # back: a fresh step and snapshot before the tree ticks again
                    if self.authority(sensing):
                        self.reason = self.authority(sensing)
                    elif self.sensing_lost(sensing):
                        # alive but silent (all sensing dropped): not a lost robot, not a map problem
                        self.reason = self.sensing_lost(sensing)
                    elif sensing.pose is None:
                        if time.perf_counter() > deadline:
                            self.reason = self._end(Failure.ROBOT_LOST, "robot lost")
                    else:
                        if self.start_clock is None:
                            self.start_clock = sensing.clock
                            on_start()
                        with self.ctx.deliberate():  # perception outside the tree, before it ticks
                            self.perception.update(sensing)
                        self.tick(sensing)
                        self.reason = self.outcome()
                    if self.groot is not None:
                        self.groot.poll()  # never blocks: answers what is waiting, with this tick's statuses
        except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM: the run directory is still written
            self.interrupted = getattr(exc, "signum", signal.SIGINT)
            self.reason = self._end(Failure.INTERRUPTED, INTERRUPTED)
        finally:
            self.bt.interrupt()
            try:
                self.link.stop()
            except LinkError as exc:  # the robot is gone: nothing left to stop
                log.info("stopping the robot: %s", exc)


def _failure_reason(root) -> tuple[Failure, str]:
    """The code and the feedback of the deepest failed leaf, as those of a failed mission
    (:attr:`Failure.TREE_FAILED` for a leaf that said no code)."""
    failed = [n for n in root.iterate() if n.status == Status.FAILURE and not n.children]
    if failed:
        leaf = failed[-1]
        return getattr(leaf, "failure", None) or Failure.TREE_FAILED, f"{leaf.name}: {leaf.feedback_message}"
    return Failure.TREE_FAILED, "tree failed"
