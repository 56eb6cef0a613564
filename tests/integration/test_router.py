"""Two 'hosts' through a Zenoh router in a Python session: the robot process and the executive
each connect to the router only, and the mission runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from namo_bt.mission import MissionOptions, run_mission
from namo_bt.robot_process import free_port
from peers import wait_ready


def test_executive_and_robot_meet_through_a_router(tmp_path):
    port = free_port()
    router_ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "namo_bt.transport.router", "--listen", router_ep],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    robot = None
    try:
        wait_ready(router, "namo-router ready")
        robot = subprocess.Popen([str(Path(sys.executable).with_name("namo-sim")), "--scenario", "room",
                                  "--seed", "1", "--listen", f"tcp/127.0.0.1:{free_port()}",
                                  "--connect", router_ep], stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True)
        wait_ready(robot, "namo-sim ready")
        result = run_mission(MissionOptions(scenario="room", seed=1, connect=router_ep,
                                            out=tmp_path / "run", quiet=True))
        assert result.report["success"], result.report["reason"]
    finally:
        for p in (robot, router):
            if p is not None:
                p.terminate()
                p.wait(10)
