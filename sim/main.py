"""``namo-sim``: one robot process (:class:`sim.server.Server`), on the namo wire
(:class:`sim.namo_wire.NamoWire`) or on rmw_zenoh's (:class:`sim.ros2_wire.Ros2Wire`), chosen by
``--wire``.

Exit codes: 0 after a clean stop (SIGINT / SIGTERM), 2 on bad input (a config, scenario or fault
spec, an endpoint that cannot be opened).
"""

from __future__ import annotations

import functools
import logging
import os
import signal
import sys
from typing import Callable

from namo_bt.config import ConfigError
from .faults import FaultSpecError
from .namo_wire import NamoWire
from .ros2_wire import Ros2Wire
from .server import PROFILE_ENV, Server, Wire, parse_args


def main(argv: list[str] | None = None) -> int:
    """``namo-sim``: 0 after a clean stop (SIGINT / SIGTERM), 2 on bad input."""
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="namo-sim: %(levelname)s: %(message)s", stream=sys.stderr)
    if args.gui:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            print("namo-sim: warning: --gui without a display; running headless", file=sys.stderr)
            args.gui = False
    server: Server | None = None
    try:
        wire: Callable[[Server], Wire] = NamoWire
        if args.wire == "ros2":
            from namo_bt.transport import ros2 as R

            R.typestore()  # RuntimeError without rosbags: said before PyBullet loads
            wire = functools.partial(Ros2Wire, domain=args.domain_id, namespace=args.namespace)
        server = Server(args, wire)
    except (ConfigError, FaultSpecError) as exc:
        print(f"namo-sim: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - reported with its reason: e.g. an endpoint that cannot be opened
        print(f"namo-sim: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2

    def on_signal(signum, frame):
        server.stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    profile_path = os.environ.get(PROFILE_ENV)
    profiler = None
    if profile_path:  # namo_bt.bench.perf_profile: the serving loop under cProfile
        import cProfile
        profiler = cProfile.Profile()
        profiler.enable()
    try:
        server.run()
    finally:
        server.close()
        if profiler is not None and profile_path:
            profiler.disable()
            profiler.dump_stats(profile_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
