"""One worker of an experiment: a robot process of its own, its missions one after another.

The same body runs in a local pool process (``--backend local``) and in a Ray task
(``--backend ray``, :mod:`namo_bt.bench.ray_backend`); the driver
(:mod:`namo_bt.bench.experiments`) writes the rows it yields.
"""

from __future__ import annotations

import ctypes
import functools
import gc
import json
from dataclasses import dataclass
from pathlib import Path

from namo_bt.bench.coverage import beliefs_at_decisions

#: a failed mission counts at the paper's time limit [s]
TIME_LIMIT = 300.0


def one_blas_thread() -> None:
    """One BLAS thread: the robot processes share the two cores, and OpenBLAS threads spin."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # comes with scikit-learn; without it, BLAS keeps its default
        return
    threadpool_limits(1)


#: glibc heaps (arenas) a process of an experiment may have, and mallopt's name for the limit
MALLOC_ARENAS, M_ARENA_MAX = 2, -8


@functools.lru_cache(maxsize=None)
def _libc(name: str):
    """The C library's function ``name``, or None where it has none (musl, macOS: no
    ``malloc_trim``, no ``mallopt``'s glibc options)."""
    try:  # the C library the interpreter itself was linked with (no ldconfig to ask)
        return getattr(ctypes.CDLL(None), name, None)
    except OSError:
        return None


def limit_malloc_arenas() -> bool:
    """At most :data:`MALLOC_ARENAS` glibc heaps in this process (``mallopt``).

    Why (issue 29, docs/results.md "Network faults and the soak"): glibc gives a new thread a
    heap of its own, up to 8 a core, unless a finished thread's heap is free, and keeps what is
    freed in each. A mission's Zenoh session and recorder run threads of their own, so an
    executive running missions one after another spread its memory over ever more heaps:
    +42.7 MB of RSS over a 40-mission soak, against +3.1 MB with two heaps (the same missions,
    no slower). Called first in each process that runs missions one after another:
    ``namo-bench`` itself (the soak) and its local pool workers; a limit set later stops new
    heaps only. Not in a Ray cluster's processes, whose environment is the cluster's. Returns
    whether this process's C library took the limit (False without glibc)."""
    mallopt = _libc("mallopt")
    return mallopt is not None and mallopt(M_ARENA_MAX, MALLOC_ARENAS) == 1


def release_mission_memory() -> None:
    """Between two missions of one process: free what the mission left in reference cycles
    (``gc.collect()``), then return to the system the C heap freed but kept by glibc
    (``malloc_trim(0)``, where the C library has it).

    Why (issue 29, docs/results.md "Network faults and the soak"): a mission ends with about
    8000 objects in reference cycles (py_trees' parent and child links, matplotlib's figure
    and its callbacks, the grids the leaves hold) and 40-45 MB of memory behind them, which
    only the collector's rare full collection frees: several missions' worth piled up between
    two. And a mission allocates and frees tens of MB of native memory at its peaks (the
    trajectory picture's ``savefig``, the planners' grids, the bag's zstd chunks), which glibc
    keeps. Both are done after a mission's report is written: no mission's figure changes.
    Costs about 0.1 s a mission."""
    gc.collect()
    trim = _libc("malloc_trim")
    if trim is not None:
        trim(0)


@dataclass(frozen=True)
class Cell:
    """One mission of an experiment."""

    experiment: str
    scenario: str
    strategy: str
    seed: int
    trial: int

    def key(self) -> tuple:
        return (self.experiment, self.scenario, self.strategy, str(self.seed), str(self.trial))


def iter_cells(cells: list[Cell], out_dir: str, estimator_config: str | None):
    """The body of a worker, on either backend: one robot process on this host's loopback, its
    missions one after another; yields each mission's row as it ends (the driver writes it)."""
    # here, not at the top: the driver imports this module and needs neither
    from namo_bt.mission import MissionOptions, run_mission
    from namo_bt.robot_process import start_robot_process

    out = Path(out_dir)
    with start_robot_process(cells[0].scenario, cells[0].seed, log_dir=out / "logs") as robot:
        for c in cells:
            run_dir = out / "runs" / f"{c.experiment}-{c.scenario}-{c.strategy}-{c.seed}"
            r = run_mission(MissionOptions(scenario=c.scenario, strategy=c.strategy, seed=c.seed,
                                           out=run_dir, connect=robot.endpoint, reset=True, quiet=True,
                                           estimator_config=estimator_config)).report
            release_mission_memory()
            yield mission_row(c, r, run_dir)


def mission_row(c, r: dict, run_dir: Path) -> dict:
    """The ``results.csv`` row of cell ``c`` from its mission's report ``r`` and run directory."""
    loc = r.get("localisation") or {}
    checked, held = beliefs_at_decisions(
        [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()], r)
    return {"experiment": c.experiment, "scenario": c.scenario, "strategy": c.strategy,
            "seed": c.seed, "trial": c.trial, "success": int(bool(r["success"])),
            "mission_time": r["mission_time"] if r["success"] else TIME_LIMIT,
            "deliberation_time": r["deliberation_time"], "decisions": len(r["decisions"]),
            "load_attempts": r["load_attempts"], "collisions": r["collisions"], "reason": r["reason"],
            "true_distance": r.get("true_distance"), "loc_inside_95": loc.get("inside_95"),
            "loc_p95_position_m": loc.get("p95_position_error"),
            "loc_p95_heading_rad": loc.get("p95_heading_error"),
            "beliefs_checked": checked, "beliefs_held": held,
            # contact onsets by what was touched (an MO may be the one being loaded)
            "contacts_walls": sum("walls" in t["what"] for t in r.get("contacts", [])),
            "contacts_mos": sum("mos" in t["what"] for t in r.get("contacts", []))}
