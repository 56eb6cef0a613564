"""Where the executive's memory goes over a soak (issue 29): ``namo-bench soak``'s missions in
one executive process, with memory looked at between them.

After missions 1, 5, 20 (and more with ``--at``) it prints the executive's resident memory
(``/proc/self/smaps_rollup``: RSS, anonymous, file-backed), what Python's allocator holds
(``tracemalloc``: traced now, and the 25 biggest growths since the previous look, by file and
line), what glibc gives back when asked (``malloc_trim(0)``: heap freed but kept), and the
modules loaded. One robot process, ``sim/reset`` between missions, mission ``i`` the room's
seed ``i mod 20``, as in the soak.

    nice -n 10 .venv/bin/python scripts/soak_memory.py --missions 20 --at 1,5,20 --out /tmp/soakmem

The look itself costs memory (tracemalloc's own tables: reported beside, not inside, the
figures); ``--no-trace`` leaves tracemalloc off, for the RSS alone. Each look runs
``gc.collect()`` first: the Python heap it reports is what is still referenced, not what waits
in reference cycles for the collector (``--garbage`` shows that: the objects and the RSS the
collection frees). Each look also gives glibc's ``mallinfo2`` (blocks in use, freed but kept)
and pymalloc's arenas. ``--collect-each`` / ``--trim-each``: ``gc.collect()`` /
``malloc_trim(0)`` after every mission (what each does to the RSS). The soak itself calls
:func:`namo_bt.bench.worker.release_mission_memory` between missions; this script does not,
unless asked with both.

    nice -n 10 .venv/bin/python scripts/soak_memory.py --missions 5 --at 2,3,4,5 --no-trace --no-trim --garbage
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import logging
import os
import shutil
import sys
import threading
import time
import tracemalloc
from collections import Counter
from pathlib import Path


def rollup() -> dict[str, float]:
    """The executive's ``smaps_rollup`` lines we read [MB]."""
    out: dict[str, float] = {}
    for line in Path("/proc/self/smaps_rollup").read_text().splitlines()[1:]:
        name, _, rest = line.partition(":")
        parts = rest.split()
        if parts and parts[-1] == "kB":
            out[name.strip()] = int(parts[0]) / 1024.0
    return out


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks",
                 "keepcost")]


def mallinfo() -> dict[str, float]:
    """glibc's ``mallinfo2()`` over all arenas [MB]: ``in_use`` (malloc'd blocks not freed,
    mmapped ones too: what C code holds), ``free_kept`` (freed blocks glibc keeps in its heaps),
    ``mmapped``; empty where there is no ``mallinfo2`` (glibc before 2.33)."""
    try:
        fn = ctypes.CDLL(None).mallinfo2
    except AttributeError:
        return {}
    fn.restype = _MallInfo2
    m = fn()
    mb = 2.0 ** 20
    return {"in_use": (m.uordblks + m.hblkhd) / mb, "free_kept": m.fordblks / mb, "mmapped": m.hblkhd / mb}


def pymalloc_arenas() -> tuple[int, float]:
    """Python's small-object allocator: its arenas now and the bytes in its used blocks [MB]
    (``sys._debugmallocstats``, which writes to the C stderr: read back from a file)."""
    import tempfile

    with tempfile.TemporaryFile() as f:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(f.fileno(), 2)
        try:
            sys._debugmallocstats()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        f.seek(0)
        text = f.read().decode(errors="replace")
    arenas, used = 0, 0.0
    for line in text.splitlines():
        if line.startswith("# arenas allocated current"):
            arenas = int(line.split("=")[-1].replace(",", ""))
        elif line.startswith("# bytes in allocated blocks"):
            used = int(line.split("=")[-1].replace(",", "")) / 2.0 ** 20
    return arenas, used


def trim() -> float:
    """RSS given back by glibc's ``malloc_trim(0)`` [MB] (freed heap kept in its arenas)."""
    before = rollup()["Rss"]
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except OSError:
        return float("nan")
    return before - rollup()["Rss"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--missions", type=int, default=20)
    ap.add_argument("--at", default="1,5,20", help="after which missions to look (comma-separated)")
    ap.add_argument("--out", default="/tmp/soak-memory")
    ap.add_argument("--scenario", default="room")
    ap.add_argument("--no-trace", action="store_true")
    ap.add_argument("--trace-from", type=int, default=1,
                    help="start tracemalloc after this mission (0: before the imports; tracing slows every allocation)")
    ap.add_argument("--frames", type=int, default=1, help="tracemalloc's frames a trace keeps")
    ap.add_argument("--no-trim", action="store_true", help="only measure what malloc_trim would free at the end")
    ap.add_argument("--no-record", action="store_true", help="no mission.mcap (namo-mission --no-record)")
    ap.add_argument("--garbage", action="store_true",
                    help="at each look, first what the cyclic garbage collector frees (by type; the bytes of "
                    "the numpy arrays in it): what a mission left in reference cycles")
    ap.add_argument("--collect-each", action="store_true",
                    help="gc.collect() after every mission (before --trim-each's malloc_trim)")
    ap.add_argument("--trim-each", action="store_true",
                    help="malloc_trim(0) after every mission, not only at the looks (what it does to the RSS)")
    args = ap.parse_args(argv)
    at = {int(a) for a in args.at.split(",") if a}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not args.no_trace and args.trace_from == 0:
        tracemalloc.start(args.frames)
    from namo_bt.mission import MissionOptions, run_mission
    from namo_bt.robot_process import start_robot_process

    prev = tracemalloc.take_snapshot() if tracemalloc.is_tracing() else None
    mods = set(sys.modules)
    print(f"before any mission: rss {rollup()['Rss']:.1f} MB, {len(sys.modules)} modules", flush=True)
    with start_robot_process(args.scenario, 0, log_dir=out / "logs") as robot:
        for i in range(args.missions):
            seed = i % 20
            run_dir = out / "runs" / f"{i:04d}"
            t0 = time.perf_counter(), time.process_time()
            result = run_mission(MissionOptions(scenario=args.scenario, strategy="namounc", seed=seed, out=run_dir,
                                                connect=robot.endpoint, reset=True, quiet=True,
                                                record=not args.no_record))
            wall, cpu = time.perf_counter() - t0[0], time.process_time() - t0[1]
            shutil.rmtree(run_dir, ignore_errors=True)
            n = i + 1
            if args.collect_each:
                gc.collect()
            trimmed = trim() if args.trim_each and n not in at else None
            r = rollup()
            line = (f"after mission {n} (seed {seed}, {'ok' if result.report['success'] else result.report['reason']}, "
                    f"{wall:.1f} s wall, {cpu:.1f} s cpu): rss {r['Rss']:.1f} MB, anon {r.get('Anonymous', 0):.1f} MB, "
                    f"file {r['Rss'] - r.get('Anonymous', 0):.1f} MB, {threading.active_count()} threads "
                    f"({len(os.listdir('/proc/self/task'))} tasks), {len(logging.getLogger().handlers)} root handlers, "
                    f"{len(os.listdir('/proc/self/fd'))} fds")
            if trimmed is not None:
                line += f", malloc_trim gave back {trimmed:.1f} MB before this rss"
            if n == args.trace_from and not args.no_trace and not tracemalloc.is_tracing():
                tracemalloc.start(args.frames)  # what is allocated from now on and kept shows below
                prev = tracemalloc.take_snapshot()
            if n not in at:
                print(line, flush=True)
                continue
            if args.garbage:
                rss_before = rollup()["Rss"]
                gc.set_debug(gc.DEBUG_SAVEALL)
                found = gc.collect()
                gc.set_debug(0)
                kinds = Counter(type(o).__name__ for o in gc.garbage)
                arrays = sum(o.nbytes for o in gc.garbage if type(o).__name__ == "ndarray" and o.base is None)
                owners = Counter(type(o).__qualname__ for o in gc.garbage
                                 if hasattr(o, "__dict__") and type(o).__module__.startswith("namo_bt"))
                gc.garbage.clear()
                gc.collect()
                print(f"   cyclic garbage: {found} objects, numpy arrays owning {arrays / 2**20:.1f} MB; "
                      f"rss {rss_before:.1f} -> {rollup()['Rss']:.1f} MB once freed; by type "
                      f"{dict(kinds.most_common(10))}; namo_bt objects {dict(owners.most_common(15))}", flush=True)
            gc.collect()
            mi = mallinfo()
            if mi:
                line += (f", malloc: in use {mi['in_use']:.1f} MB (mmapped {mi['mmapped']:.1f}), "
                         f"freed but kept {mi['free_kept']:.1f} MB")
            n_arenas, py_used = pymalloc_arenas()
            line += f", pymalloc: {n_arenas} arenas, {py_used:.1f} MB in used blocks"
            new_mods = sorted(set(sys.modules) - mods)
            mods = set(sys.modules)
            line += f", {len(sys.modules)} modules (+{len(new_mods)})"
            if tracemalloc.is_tracing():
                traced, peak = tracemalloc.get_traced_memory()
                line += (f", tracemalloc: traced {traced / 2**20:.1f} MB (peak {peak / 2**20:.1f}), "
                         f"its own tables {tracemalloc.get_tracemalloc_memory() / 2**20:.1f} MB")
            if not args.no_trim:
                line += f", malloc_trim gave back {trim():.1f} MB (rss now {rollup()['Rss']:.1f} MB)"
            print(line, flush=True)
            if new_mods:
                tops = Counter(m.split(".")[0] for m in new_mods)
                print("   new modules by package:", dict(tops.most_common(15)), flush=True)
            if prev is not None:
                snap = tracemalloc.take_snapshot().filter_traces(
                    [tracemalloc.Filter(False, tracemalloc.__file__)])
                for kind in ("filename", "lineno"):
                    print(f"   growth since the last look, by {kind}:", flush=True)
                    for stat in snap.compare_to(prev, kind)[:25]:
                        if stat.size_diff < 100_000:
                            break
                        print(f"     {stat.size_diff / 2**20:+7.2f} MB {stat.count_diff:+8d} blocks  "
                              f"{stat.traceback.format()[-1].strip() if kind == 'filename' else stat.traceback}",
                              flush=True)
                prev = snap
            types = Counter(type(o).__name__ for o in gc.get_objects())
            print("   gc objects by type:", dict(types.most_common(12)), flush=True)
    if args.no_trim:
        print(f"at the end: malloc_trim gave back {trim():.1f} MB (rss now {rollup()['Rss']:.1f} MB)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
