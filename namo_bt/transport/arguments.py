"""The command-line arguments both processes take alike: the clock and the wire.

``namo-mission`` and ``namo-sim`` must agree on these (a lockstep executive needs a lockstep
robot, a ros2 wire a realtime clock), so they are declared once, here; each command checks
them its own way (``namo-sim`` at parsing, the mission as bad input of its options).
"""

from __future__ import annotations

import argparse

CLOCKS = ("lockstep", "realtime")
WIRES = ("namo", "ros2")


def add_clock_arguments(ap: argparse.ArgumentParser) -> None:
    """``--clock`` and ``--rtf``."""
    ap.add_argument("--clock", choices=CLOCKS, default="lockstep",
                    help="lockstep: the robot clock advances only when the executive steps it "
                         "(seeded runs repeat); realtime: on its own (default %(default)s)")
    ap.add_argument("--rtf", type=float, default=1.0, help="real-time factor of the realtime clock")


def add_wire_arguments(ap: argparse.ArgumentParser) -> None:
    """``--wire``, ``--domain-id`` and ``--namespace``."""
    ap.add_argument("--wire", choices=WIRES, default="namo",
                    help="namo: this project's keys (docs/protocol.md); ros2: rmw_zenoh's, a ROS 2 "
                         "robot's topics and services (realtime clock only; docs/operations.md)")
    ap.add_argument("--domain-id", type=int, default=0, help="ROS_DOMAIN_ID of the ros2 wire")
    ap.add_argument("--namespace", default="", help="the robot's ROS namespace on the ros2 wire")
