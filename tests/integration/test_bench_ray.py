"""``namo-bench EXPERIMENT --backend ray``: the same rows as the local backend for the same
seeds, resume, a killed worker's missions retried and reported, and the flags' bad input.

Ray here is a real local instance (started by the driver, on 127.0.0.1 only, its temporary
folder a short one of the test's), its tasks each with a real robot process."""

from __future__ import annotations

import contextlib
import csv
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterator

import pytest
from waits import wait_until

from namo_bt.bench import cli

#: lockstep missions of the room's grid: two draws of NAMOUnc, two workers
GRID = ["overall", "--scenarios", "room", "--strategies", "namounc", "--trials", "2", "--workers", "2"]
#: the wall-clock fields: everything else in a row is robot time or counts and must repeat
WALL_CLOCK = {"deliberation_time"}


@pytest.fixture
def ray_tmp(monkeypatch):
    """A short RAY_TMPDIR (Ray's socket paths must stay under 108 bytes), removed afterwards."""
    path = tempfile.mkdtemp(prefix="nb-ray-")
    monkeypatch.setenv("RAY_TMPDIR", path)
    yield path
    shutil.rmtree(path, ignore_errors=True)


def _rows(out: Path) -> dict[tuple, dict]:
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    keyed = {(r["scenario"], r["strategy"], r["seed"]): r for r in rows}
    assert len(keyed) == len(rows), "a mission written twice"
    return keyed


def test_both_backends_give_the_same_rows_and_ray_resumes(tmp_path, ray_tmp, capsys):
    local, ray_out = tmp_path / "local", tmp_path / "ray"
    assert cli.main(GRID + ["--out", str(local)]) == 0
    capsys.readouterr()
    assert cli.main(GRID + ["--out", str(ray_out), "--backend", "ray"]) == 0
    out = capsys.readouterr().out
    assert "Ray 2." in out and " at 127.0.0.1:" in out, out  # a local instance, on loopback
    assert "1 mission (from room namounc seed 0) on" in out
    a, b = _rows(local), _rows(ray_out)
    assert sorted(a) == sorted(b) == [("room", "namounc", "0"), ("room", "namounc", "1")]
    for key in a:
        for name in a[key]:
            if name not in WALL_CLOCK:
                assert a[key][name] == b[key][name], (key, name, a[key][name], b[key][name])
    assert all(float(r["mission_time"]) > 0 for r in b.values())
    # each mission's run directory on the node that ran it: here, under --out
    assert (ray_out / "runs" / "overall-room-namounc-1" / "report.json").exists()
    # a rerun resumes: nothing left to run, Ray not even needed for it
    assert cli.main(GRID + ["--out", str(ray_out), "--backend", "ray"]) == 0
    assert "0 missions to run (2 already" in capsys.readouterr().out


def _as_a_terminal_starts_it() -> None:
    """Ctrl-C reaches a foreground command: SIGINT as Python's default. A suite started in the
    background of a non-interactive shell inherits SIGINT ignored (POSIX), and a Python started
    so keeps ignoring it: the Ctrl-C test would then test the shell, not namo-bench."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def _streamed(cmd: list[str]) -> Iterator[tuple[subprocess.Popen, list[str]]]:
    """``cmd`` running, its output lines gathered as they come; killed on the way out if it runs on."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"), preexec_fn=_as_a_terminal_starts_it)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        yield proc, lines
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        reader.join(5)


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its parent counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def test_a_killed_workers_missions_are_retried_and_reported(tmp_path, ray_tmp):
    out = tmp_path / "ray"
    cmd = [sys.executable, "-m", "namo_bt.bench.cli", "overall", "--scenarios", "room", "--strategies",
           "namounc", "--trials", "3", "--workers", "2", "--backend", "ray", "--out", str(out)]
    with _streamed(cmd) as (proc, lines):
        # seeds 0 and 2 are one chunk: kill its worker once seed 0's row is in, during seed 2
        wait_until(lambda: any("room namounc seed 0: ok" in line for line in lines), 120.0, interval=0.05,
                   message="the first mission of the two-mission chunk ends")
        start = next(line for line in lines if "2 missions (from room namounc seed 0)" in line)
        worker = int(start.rsplit("worker pid", 1)[1].split()[0])
        robots_before = _robot_pids(worker)
        assert robots_before, "the worker runs its robot process"
        os.kill(worker, signal.SIGKILL)
        proc.wait(timeout=150)
    text = "".join(lines)
    assert proc.returncode == 0, text
    assert f"worker pid {worker} on" in text and "failed (" in text, text
    assert "retrying its 1 missions without a row (attempt 2 of 3): room namounc seed 2" in text, text
    assert "room namounc seed 2: ok" in text
    rows = _rows(out)
    assert sorted(rows) == [("room", "namounc", str(s)) for s in range(3)]
    # the dead worker's robot process did not outlive it (the reaper stopped it)
    try:
        for pid in robots_before:
            wait_until(lambda pid=pid: not _alive(pid), 15.0, interval=0.1, message=f"robot process {pid} stops")
    finally:
        for pid in robots_before:
            if _alive(pid):
                os.killpg(pid, signal.SIGKILL)


def _robot_pids(worker: int) -> list[int]:
    """The robot processes (``namo-sim`` / ``sim.main``) whose parent is ``worker``."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == worker and (b"namo-sim" in cmdline or b"sim.main" in cmdline):
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.parametrize("when", ["running", "starting"])
def test_the_reaper_stops_the_robot_process_of_a_killed_worker(tmp_path, when):
    """A worker killed while its robot process runs, or while it waits for its ready line."""
    script = ("import sys, time, subprocess\n"
              "from namo_bt.bench.reaper import Reaper\n"
              "from namo_bt.robot_process import sim_command, start_robot_process\n"
              "reaper = Reaper()\n"
              "if sys.argv[2] == 'running':\n"
              "    robot = start_robot_process('room', 0, log_dir=sys.argv[1])\n"
              "else:\n"
              "    robot = subprocess.Popen(sim_command() + ['--scenario', 'room'], start_new_session=True,\n"
              "                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)\n"
              "print(robot.pid, flush=True)\n"
              "time.sleep(120)\n")
    worker = subprocess.Popen([sys.executable, "-c", script, str(tmp_path), when], stdout=subprocess.PIPE,
                              text=True)
    robot = None
    try:
        robot = int(worker.stdout.readline())
        assert _alive(robot)
        worker.send_signal(signal.SIGKILL)
        worker.wait(10)
        wait_until(lambda: not _alive(robot), 15.0, interval=0.05, message="the reaper stops the robot process")
    finally:
        worker.kill()
        worker.wait(10)
        if robot is not None and _alive(robot):
            os.killpg(robot, signal.SIGKILL)


def test_the_reaper_leaves_alone_what_it_did_not_see_started(tmp_path):
    from namo_bt.bench.reaper import Reaper

    before = subprocess.Popen(["sleep", "60"], start_new_session=True)
    try:
        with Reaper():
            pass
        time.sleep(0.2)
        assert before.poll() is None, "a process started before the reaper is not the worker's to stop"
        assert "NAMO_BENCH_REAPER" not in os.environ
    finally:
        before.kill()
        before.wait(5)


def test_ray_flags_bad_input_exits_2(tmp_path, capsys, monkeypatch):
    out = str(tmp_path / "x")
    assert cli.main(["overall", "--scenarios", "room,attic", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "--scenarios" in err and "attic" in err and "room" in err
    assert cli.main(["blockage", "--scenarios", "room", "--out", out]) == 2  # not in blockage's grid
    assert "warehouse-ABE" in capsys.readouterr().err
    assert cli.main(["perf", "--backend", "ray", "--out", out]) == 2
    assert "for the experiments only" in capsys.readouterr().err
    assert cli.main(["overall", "--ray-address", "auto", "--out", out]) == 2
    assert "needs --backend ray" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    assert cli.main(["overall", "--backend", "ray", "--out", out]) == 2
    assert "pip install -e '.[cluster]'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_no_cluster_at_the_address_exits_3_naming_it(tmp_path, ray_tmp, capsys, monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)  # ray_tmp: no cluster was started in its folder
    assert cli.main(["overall", "--scenarios", "room", "--strategies", "namounc", "--trials", "1",
                     "--backend", "ray", "--ray-address", "auto", "--out", str(tmp_path / "x")]) == 3
    err = capsys.readouterr().err
    assert "cannot reach Ray at auto" in err and "Traceback" not in err
    assert not (tmp_path / "x" / "results.csv").exists()


def _descendants(root: int) -> set[int]:
    """The live processes below ``root`` (children, their children, ...)."""
    parents: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parents[int(stat.parent.name)] = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
    below, frontier = set(), {root}
    while frontier:
        frontier = {pid for pid, ppid in parents.items() if ppid in frontier and pid not in below}
        below |= frontier
    return {pid for pid in below if _alive(pid)}


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_ctrl_c_stops_every_process(tmp_path, ray_tmp, backend):
    out = tmp_path / backend
    cmd = [sys.executable, "-m", "namo_bt.bench.cli", "overall", "--scenarios", "room", "--strategies",
           "namounc", "--trials", "1", "--backend", backend, "--out", str(out)]
    below: set[int] = set()
    with _streamed(cmd) as (proc, lines):
        def robots_running() -> bool:
            below.clear()
            below.update(_descendants(proc.pid))
            return bool(_robots(below))

        # as soon as the worker has started its robot process: the reaper must stop it even
        # before it is ready
        wait_until(robots_running, 120.0, interval=0.05, message="the worker starts its robot process")
        proc.send_signal(signal.SIGINT)  # the driver only, as a kill would
        proc.wait(timeout=60)
    text = "".join(lines)
    assert proc.returncode == 130, text
    assert "interrupted" in text and "the same command resumes" in text and "Traceback" not in text, text
    try:
        wait_until(lambda: not any(_alive(p) for p in below), 30.0, interval=0.1,
                   message="every worker, robot process and Ray process stops")
    finally:
        for pid in below:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def _robots(pids: set[int]) -> list[int]:
    out = []
    for pid in pids:
        try:
            if b"namo-sim" in Path(f"/proc/{pid}/cmdline").read_bytes():
                out.append(pid)
        except OSError:
            continue
    return out
