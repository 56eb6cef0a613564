"""``namo-mission`` (run one mission) and ``namo-watch`` (the live tree from another terminal)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from namo_bt.transport import protocol as P
from namo_bt.transport.arguments import add_clock_arguments, add_wire_arguments
from namo_bt.belief_store import default_state_dir
from namo_bt.config import ConfigError
from namo_bt import interrupts

EXIT_BAD_INPUT = 2




def mission_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="namo-mission",
        description="Run one NAMO mission: the behaviour tree drives the robot to its goal, "
                    "deciding at each movable-obstacle blockage whether to bypass or remove it.",
        epilog="Exit codes: 0 goal reached, 1 mission failed (time limit, no way, sensing lost, "
               "conflicting sensing), 2 bad input, 3 robot process lost, or held or taken over "
               "by another executive, 130 / 143 interrupted (SIGINT / SIGTERM).")
    ap.add_argument("--scenario", default="warehouse-ABE", help="scenario name or YAML file (default: %(default)s)")
    ap.add_argument("--strategy", default="namounc", help="namounc, namounc_no_action_unc, "
                    "namounc_no_blockage_unc, priority_bypass, priority_removal, random_choice, informed, namounc_expected, lamb")
    ap.add_argument("--seed", type=int, default=0, help="start/goal draw and every random process")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default runs/<time>-<scenario>-<strategy>)")
    ap.add_argument("--connect", default=None, metavar="ENDPOINT",
                    help="attach to a running robot process or Zenoh router instead of starting one")
    add_clock_arguments(ap)
    ap.add_argument("--gui", action="store_true", help="show PyBullet's window (needs a display)")
    ap.add_argument("--zenoh-config", default=None, metavar="FILE",
                    help="Zenoh JSON5 file of the executive's session (TLS, credentials), "
                         "e.g. certs/executive.json5 from scripts/make_certs.sh")
    ap.add_argument("--tree", default=None, help="tree file overriding the strategy's trees/*.xml")
    ap.add_argument("--robot-config", default=None,
                    help="robot.yaml, the robot's spec, read by both processes (default configs/robot.yaml)")
    ap.add_argument("--truth-config", default=None, metavar="FILE",
                    help="the simulated robot's noise, drift and slip, handed to the robot process "
                         "this command starts and never read here (default configs/robot-truth.yaml; "
                         "configs/robot-truth-ideal.yaml: the ideal robot)")
    ap.add_argument("--estimator-config", default=None, help="estimators.yaml (default configs/estimators.yaml)")
    ap.add_argument("--state", type=Path, default=default_state_dir(),
                    help="folder of the success rates learned in earlier missions (default %(default)s)")
    ap.add_argument("--fresh", action="store_true",
                    help="start from the scenario's priors and save nothing (experiments)")
    ap.add_argument("--take-over", action="store_true",
                    help="take the robot from the executive that holds it (that one's commands are "
                         "refused from then on and its mission fails)")
    ap.add_argument("--groot", type=int, default=None, metavar="PORT",
                    help="serve the tree to Groot2 (BehaviorTree.CPP 4's monitor protocol): "
                         "ZeroMQ REP on PORT, PUB on PORT+1 (Groot2's default is 1667)")
    ap.add_argument("--groot-address", default="127.0.0.1", metavar="ADDR",
                    help="interface the Groot2 ports bind (default %(default)s; 0.0.0.0 for all)")
    ap.add_argument("--no-record", action="store_true",
                    help="write no mission.mcap (the rosbag2 bag of the mission) into the run directory")
    ap.add_argument("--record-images", action="store_true",
                    help="record the camera's whole image too (sensor_msgs/CompressedImage, JPEG, 1 Hz, "
                         "/camera/image/compressed; about 3.5 kB a frame in the room): the robot process "
                         "started here is asked for them; with --connect start namo-sim with --images")
    ap.add_argument("--foxglove", type=int, default=None, metavar="PORT",
                    help="serve the bag's topics live to Foxglove (Foxglove WebSocket protocol) on "
                         "PORT (Foxglove's default is 8765)")
    ap.add_argument("--foxglove-address", default="127.0.0.1", metavar="ADDR",
                    help="interface the Foxglove server binds (default %(default)s; 0.0.0.0 for all)")
    add_wire_arguments(ap)
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def _interrupt(signum: int) -> None:
    """Ctrl-C and SIGTERM end a mission alike: the tree is stopped, the robot stopped, the run
    directory written with reason ``interrupted``; the exit code tells which (130, 143). Raised
    where the tick loop can stop cleanly (:mod:`namo_bt.interrupts`)."""
    from namo_bt.mission import Interrupted

    raise Interrupted(signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``namo-mission``."""
    args = mission_parser().parse_args(argv)
    from namo_bt.bench.worker import one_blas_thread
    from namo_bt.transport.link import AuthorityError, LinkError
    from namo_bt.mission import MissionOptions, run_mission

    one_blas_thread()
    from namo_bt.robot_process import RobotProcessError

    opts = MissionOptions(scenario=args.scenario, strategy=args.strategy, seed=args.seed, out=args.out,
                          connect=args.connect, clock=args.clock, rtf=args.rtf, gui=args.gui,
                          tree=args.tree, quiet=args.quiet, robot_config=args.robot_config,
                          truth_config=args.truth_config,
                          estimator_config=args.estimator_config,
                          state=None if args.fresh else args.state, zenoh_config=args.zenoh_config,
                          take_over=args.take_over, groot=args.groot,
                          groot_address=args.groot_address, wire=args.wire,
                          domain_id=args.domain_id, namespace=args.namespace,
                          record=not args.no_record, foxglove=args.foxglove,
                          foxglove_address=args.foxglove_address, record_images=args.record_images)
    interrupts.install(_interrupt)
    try:
        result = run_mission(opts)
    except ConfigError as err:
        print(f"namo-mission: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RobotProcessError as err:
        print(f"namo-mission: the robot process did not start: {err}", file=sys.stderr)
        # its own bad input (e.g. a --truth-config only it reads) is bad input of this command
        return EXIT_BAD_INPUT if err.returncode == 2 else 3
    except AuthorityError as err:
        print(f"namo-mission: refused: {err}; --take-over takes the robot from its holder",
              file=sys.stderr)
        return 3
    except LinkError as err:
        print(f"namo-mission: cannot reach the robot: {err}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:  # Interrupted from the handlers; plain if raised elsewhere
        signum = getattr(exc, "signum", signal.SIGINT)
        ran = getattr(exc, "result", None)
        where = f"; run directory: {ran.out}" if ran is not None else ""
        print(f"namo-mission: interrupted ({signal.Signals(signum).name}); robot stopped{where}",
              file=sys.stderr)
        return 128 + signum
    r = result.report
    verdict = "GOAL REACHED" if r["success"] else f"FAILED ({r['reason']})"
    print(f"\nnamo-mission: {verdict}: {r['scenario']} / {r['strategy']} / seed {r['seed']}\n"
          f"  mission time {r['mission_time']:.1f} s (robot clock), deliberation "
          f"{r['deliberation_time']:.2f} s (wall), distance {r['distance']:.1f} m, "
          f"{len(r['decisions'])} decisions, {r['load_attempts']} load attempts, "
          f"{r['collisions']} contacts\n  run directory: {result.out}")
    store = r.get("belief_store") or {}
    if store.get("unsaved_file"):  # counts at stake: the command that saves them, last
        state = Path(store["database"]).parent
        print(f"  {store['unsaved_attempts']} load attempts left unsaved: python -m namo_bt.belief_store merge "
              f"{store['unsaved_file']} --state {state}")
    return result.exit_code


def watch_main(argv: list[str] | None = None) -> int:
    """Entry point of ``namo-watch``: print the live tree and the decisions of a mission, in
    the lines of ``namo-mission``; exit after the mission ends (``--follow``: wait for the next)."""
    ap = argparse.ArgumentParser(prog="namo-watch", description="Live view of a mission's tree "
                                 "(bt/snapshot) and decisions (mission/events).")
    ap.add_argument("--connect", default=P.DEFAULT_LISTEN, help="endpoint of the robot process or router")
    ap.add_argument("--robot", default=P.DEFAULT_ROBOT)
    ap.add_argument("--once", action="store_true", help="exit after the first snapshot")
    ap.add_argument("--follow", action="store_true", help="after a mission ends, wait for the next")
    ap.add_argument("--zenoh-config", default=None, metavar="FILE", help="Zenoh JSON5 file (secured transport)")
    ap.add_argument("--timeout", type=float, default=None, help="give up after this many seconds")
    args = ap.parse_args(argv)
    import zenoh

    from namo_bt.observe.console import Console

    cfg = P.zenoh_config(listen=[], connect=[args.connect], mode="client")
    done = threading.Event()
    lock = threading.Lock()
    console = Console(lambda line: print(line, flush=True))

    def on_snapshot(sample) -> None:
        try:
            with lock:  # the console's clock is shared with the events' thread
                print("\n".join(_snapshot_lines(P.decode_json(sample.payload.to_bytes()), console)),
                      flush=True)
        except (P.DecodeError, KeyError, TypeError, ValueError):
            return
        if args.once:
            done.set()

    def on_event(sample) -> None:
        try:
            e = P.decode_json(sample.payload.to_bytes())
            with lock:
                console.event(e)
        except (P.DecodeError, KeyError, TypeError, ValueError):
            return
        if e.get("event") == "mission_end":
            if args.follow:
                print("namo-watch: waiting for the next mission", flush=True)
            else:
                done.set()

    try:
        session = zenoh.open(P.zenoh_session_config(cfg, args.zenoh_config))
    except (ValueError, zenoh.ZError) as exc:  # a bad file; nobody at the endpoint
        print(f"namo-watch: cannot connect to {args.connect}: {P.zenoh_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    subs = [session.declare_subscriber(P.key(P.BT_SNAPSHOT, args.robot), on_snapshot),
            session.declare_subscriber(P.key(P.MISSION_EVENTS, args.robot), on_event)]
    print(f"namo-watch: waiting for a mission of robot {args.robot} at {args.connect} "
          "(Ctrl-C to stop)", flush=True)
    try:
        if not done.wait(args.timeout):
            print(f"namo-watch: gave up after {args.timeout:g} s", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        del subs
        session.close()
    return 0


def _snapshot_lines(snap: dict, console) -> list[str]:
    """A ``bt/snapshot`` as lines: a header on mission time, then one node a line, indented
    under its parent, with the status marks of ``snapshots.txt``."""
    from namo_bt.observe.dumps import status_mark

    stamp = float(snap["stamp"])
    if console.origin is None and "mission_time" in snap:  # joined after the mission started
        console.start(stamp - float(snap["mission_time"]))
    t = stamp - console.origin if console.origin is not None else float(snap.get("mission_time", 0.0))
    lines = [f"--- t={t:.2f} s  tick {snap['tick']} ---"]
    for n in snap["nodes"]:
        fb = f"  [{n['feedback']}]" if n.get("feedback") else ""
        lines.append(f"{'    ' * int(n.get('depth', 0))}{status_mark(n['status'])} {n.get('label', n['node'])}{fb}")
    return lines
