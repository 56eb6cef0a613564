"""What recording mission.mcap costs a lockstep mission: wall time with and without it, and the
recorder's CPU time, on a room and a warehouse-ABE mission.

Usage: PYTHONPATH=. python scripts/bag_overhead.py [ROUNDS] [--images]   (default 3)

The missions run in one process on one robot process (as ``namo-bench perf --sections mission``
runs them), recording on and off alternated (the order flips each round). For each mission with
recording it also prints the CPU time of the recorder's calls in the tick loop's thread
(``tick``, ``event``, ``status``, by ``time.thread_time``) and of its writer thread.

``--images``: "on" is recording with ``--record-images`` on a robot process started with
``--images``, "off" recording without images on one started without (two robot processes, one
idle while the other runs); each line also gives the robot process's CPU time for the mission.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import namo_bt.observe.bag as B

CASES = [("room", 1), ("warehouse-ABE", 0)]
spent = {"calls": 0.0, "writer": 0.0}


def _timed(f):
    def g(self, *a, **k):
        t0 = time.thread_time()
        try:
            return f(self, *a, **k)
        finally:
            spent["calls"] += time.thread_time() - t0
    return g


def _timed_run(f):
    def g(self):
        t0 = time.thread_time()
        f(self)
        spent["writer"] += time.thread_time() - t0
    return g


def _cpu(pid: int) -> float:
    """User + system CPU time [s] of process ``pid`` so far (Linux /proc)."""
    import os

    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main(rounds: int, images: bool = False) -> None:
    for name in ("tick", "event", "status"):
        setattr(B.MissionRecorder, name, _timed(getattr(B.MissionRecorder, name)))
    B.MissionRecorder._run = _timed_run(B.MissionRecorder._run)  # type: ignore[method-assign]
    from namo_bt.bench.worker import one_blas_thread
    from namo_bt.mission import MissionOptions, run_mission
    from namo_bt.robot_process import start_robot_process

    one_blas_thread()
    walls: dict[tuple[str, bool], list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp, start_robot_process("room", 1, log_dir=Path(tmp)) as plain, \
            start_robot_process("room", 1, log_dir=Path(tmp), extra_args=["--images"] if images else []) as imaging:
        for i in range(rounds):
            for scenario, seed in CASES:
                for record in ((True, False) if i % 2 == 0 else (False, True)):
                    spent.update(calls=0.0, writer=0.0)
                    out = Path(tmp) / f"{scenario}-{i}-{record}"
                    robot = imaging if images and record else plain
                    t0, c0, r0 = time.perf_counter(), time.process_time(), _cpu(robot.pid)
                    r = run_mission(MissionOptions(scenario=scenario, seed=seed, out=out, connect=robot.endpoint,
                                                   reset=True, quiet=True, record=record or images,
                                                   record_images=images and record)).report
                    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                    robot_cpu = _cpu(robot.pid) - r0
                    walls.setdefault((scenario, record), []).append(wall)
                    extra = (f"  bag {(out / B.BAG_FILE).stat().st_size / 1e6:.2f} MB, recorder {spent['calls']:.3f} s "
                             f"in the tick loop ({1e3 * spent['calls'] / r['ticks']:.2f} ms a tick) + "
                             f"{spent['writer']:.3f} s writer, of {cpu:.2f} s CPU") if record or images else ""
                    print(f"{scenario:14s} {'on ' if record else 'off'} wall {wall:6.2f} s  mission "
                          f"{r['mission_time']:.1f} s{extra}  robot {robot_cpu:.2f} s CPU", flush=True)
    on = sum(sum(v) for (s, rec), v in walls.items() if rec)
    off = sum(sum(v) for (s, rec), v in walls.items() if not rec)
    for scenario, _ in CASES:
        print(f"median {scenario}: on {statistics.median(walls[(scenario, True)]):.2f} s, "
              f"off {statistics.median(walls[(scenario, False)]):.2f} s")
    print(f"all: on {on:.1f} s, off {off:.1f} s: {100 * (on / off - 1):+.1f}%")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--images"]
    main(int(args[0]) if args else 3, images="--images" in sys.argv[1:])
