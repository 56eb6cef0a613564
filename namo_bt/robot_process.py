"""Start and stop a ``namo-sim`` robot process on loopback (the embedded default of the commands).

The one launcher of the robot process: ``namo-mission`` without ``--connect``, every
``namo-bench`` worker, the sim benchmark and the tests start their robot process with
:func:`start_robot_process`: a child on a free 127.0.0.1 port, waited for (bounded) until it
prints its ready line (``namo-sim ready: robot=... listen=... scenario=... seed=... clock=...``),
stopped with SIGTERM, a bounded wait, then SIGKILL. Its stdout and stderr go to one log file (a
file never fills up like a pipe), so that a failure can be read afterwards; a child that dies
while starting is reported with the tail of that log.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

READY_MARK = "namo-sim ready"


class RobotProcessError(RuntimeError):
    """The robot process did not start, or died while starting.

    Args:
        message: what happened, with the child's log tail
        returncode: the child's exit code when it exited (2: bad input, e.g. its
            ``--truth-config``), None when it hung
    """

    def __init__(self, message: str, returncode: int | None = None):
        super().__init__(message)
        self.returncode = returncode


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class RobotProcess:
    """A running ``namo-sim`` child.

    Args:
        proc: the child process
        endpoint: where it listens (``tcp/127.0.0.1:PORT``)
        log_path: the file holding its stdout and stderr
        robot: its robot id (keys ``namo/<robot>/...``)
    """

    def __init__(self, proc: subprocess.Popen, endpoint: str, log_path: Path, robot: str = "robot0"):
        self.proc = proc
        self.endpoint = endpoint
        self.log_path = log_path
        self.robot = robot
        self.ready_line = ""  # the child's ready line, once seen

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self.proc.pid

    def running(self) -> bool:
        """True while the child has not exited."""
        return self.proc.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        """The last lines of the child's output."""
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def find_ready_line(self) -> str:
        """The ready line if the child printed it by now (also kept in :attr:`ready_line`)."""
        if not self.ready_line:
            try:
                text = self.log_path.read_text(errors="replace")
            except OSError:
                return ""
            for line in text.split("\n")[:-1]:  # whole lines only
                if line.startswith(READY_MARK):
                    self.ready_line = line.strip()
                    break
        return self.ready_line

    def startup_warnings(self) -> list[str]:
        """The warnings the child printed before its ready line (``namo-sim: warning: ...``,
        e.g. ``--gui`` without a display), for the console of the command that started it."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return []
        before = text.split(READY_MARK, 1)[0]
        return [line.strip() for line in before.splitlines() if "warning:" in line]

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, wait up to ``timeout`` [s], then SIGKILL and wait up to ``timeout`` [s]
        again; returns the exit code (None if even SIGKILL did not end it in time)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                try:
                    self.proc.wait(timeout)
                except subprocess.TimeoutExpired:
                    return None
        return self.proc.returncode

    def __enter__(self) -> RobotProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def sim_command() -> list[str]:
    """The command that runs ``namo-sim`` with this interpreter."""
    script = Path(sys.executable).with_name("namo-sim")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "namo_sim.main"]


def start_robot_process(scenario: str, seed: int = 0, clock: str = "lockstep", rtf: float | None = None,
                        robot: str = "robot0", gui: bool = False, extra_args: list[str] | None = None,
                        log_dir: str | Path | None = None, timeout: float = 60.0,
                        lease_ms: int = 1000, robot_config: str | Path | None = None,
                        env: dict[str, str] | None = None,
                        truth_config: str | Path | None = None) -> RobotProcess:
    """Start ``namo-sim`` on a free loopback port and wait for its ready line.

    Args:
        scenario: scenario name or file
        seed: seed of the scenario draw and of every random process in the robot
        clock: ``lockstep`` or ``realtime``
        rtf: real-time factor in realtime mode
        robot: robot id
        gui: open PyBullet's window
        extra_args: more ``namo-sim`` flags
        log_dir: where the child's log goes (a temporary folder by default)
        timeout: wall-clock bound on the start [s]
        lease_ms: the child's Zenoh lease: a hung robot process loses its liveliness token
            after about this long [ms]
        robot_config: the robot.yaml the robot process simulates (default configs/robot.yaml);
            the executive must read the same file
        truth_config: the simulated robot's noise, drift and slip (default
            configs/robot-truth.yaml): only its path is handed on, the caller never reads it
        env: more environment variables of the child (e.g. ``NAMO_SIM_PROFILE``)
    """
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    cmd = sim_command() + ["--scenario", str(scenario), "--seed", str(seed), "--clock", clock,
                           "--listen", endpoint, "--robot", robot, "--lease-ms", str(int(lease_ms))]
    if rtf is not None:
        cmd += ["--rtf", str(rtf)]
    if robot_config is not None:
        cmd += ["--robot-config", str(robot_config)]
    if truth_config is not None:
        cmd += ["--truth-config", str(truth_config)]
    if gui:
        cmd.append("--gui")
    cmd += list(extra_args or [])
    log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="namo-sim-"))
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"namo-sim-{port}.log"
    child_env = dict(os.environ, PYTHONUNBUFFERED="1", **(env or {}))
    with open(log_path, "w", encoding="utf-8") as log:  # the child keeps its own descriptor
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=child_env, start_new_session=True)
    child = RobotProcess(proc, endpoint, log_path, robot)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if child.find_ready_line():
            return child
        if proc.poll() is not None:
            raise RobotProcessError(
                f"namo-sim exited with code {proc.returncode} while starting:\n{child.log_tail()}",
                proc.returncode)
        time.sleep(0.05)
    child.stop()
    raise RobotProcessError(f"namo-sim not ready after {timeout:.0f} s:\n{child.log_tail()}")
