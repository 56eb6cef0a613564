"""The paper's experiments as mission grids: ``namo-bench action|sr-bias|blockage|overall|all``.

Each experiment is a list of cells (scenario, strategy, seed, trial). Workers are processes here
(``--backend local``) or Ray tasks (``--backend ray``, :mod:`namo_bt.bench.ray_backend`), each
with its own robot process (reset between missions, lockstep, seeded); the driver appends every
finished mission's row to ``results.csv`` as it arrives, so an interrupted run resumes without
redoing missions.
Failures are counted as the paper counts them: at the 300 s time limit. ``summary.md`` gives
mean ± std with a 95% confidence interval per cell beside the paper's numbers, and a paired
t-test (same seeds, same draws) against NAMOUnc; ``<experiment>_<env>.png`` are the box plots.
"""

from __future__ import annotations

import csv
import multiprocessing
import pickle
import time
from pathlib import Path

import numpy as np

from namo_bt.bench.worker import Cell, iter_cells, limit_malloc_arenas

FIELDS = ["experiment", "scenario", "strategy", "seed", "trial", "success", "mission_time",
          "deliberation_time", "decisions", "load_attempts", "collisions", "reason",
          "true_distance", "loc_inside_95", "loc_p95_position_m", "loc_p95_heading_rad",
          "beliefs_checked", "beliefs_held", "contacts_walls", "contacts_mos"]
WAREHOUSE = ["warehouse-ABC", "warehouse-AB", "warehouse-BC", "warehouse-ABE", "warehouse-ABD",
             "warehouse-BCE"]
#: beside the paper's six: every way to the goal blocked (A, B, D and E), where bypassing alone fails
ALL_BLOCKED = ["warehouse-ABDE"]
ALL_STRATEGIES = ["namounc", "priority_bypass", "priority_removal", "random_choice",
                  "namounc_no_action_unc", "namounc_no_blockage_unc", "informed",
                  "namounc_expected", "namounc_expected_no_action_unc", "namounc_expected_no_blockage_unc",
                  # the paper's fourth baseline (Muguira-Iturralde et al. 2023; issue 27)
                  "lamb"]
#: the paper's ablations, and the same under the expected time with recourse
BLOCKAGE_PAIRS = ["namounc", "namounc_no_blockage_unc", "namounc_expected", "namounc_expected_no_blockage_unc"]
ACTION_PAIRS = ["namounc", "namounc_no_action_unc", "namounc_expected", "namounc_expected_no_action_unc"]

#: paper numbers [s] for summary.md (mean ± std where the paper gives them)
PAPER = {
    ("blockage", "warehouse-AB", "namounc_no_blockage_unc"): "67.04 ± 2.54",
    ("blockage", "warehouse-AB", "namounc"): "77.77 ± 2.63",
    ("blockage", "warehouse-ABE", "namounc_no_blockage_unc"): "141.02 ± 16.81",
    ("blockage", "warehouse-ABE", "namounc"): "90.08 ± 2.25",
    ("overall", "room", "namounc"): "79.56 (mean)",
    ("overall", "room", "priority_removal"): "77.68 (mean)",
    ("overall", "room", "priority_bypass"): "300 (always fails)",
}


#: start/goal draws per (scenario, strategy) when ``--trials`` is not given: 20 a cell in the
#: ablations, 12 a warehouse configuration in the overall comparison (72 a world with the six
#: configurations of the paper, like its ~70) and 70 in the room
PROTOCOL_DRAWS = {"blockage": 20, "action": 20, "sr-bias": 20, "overall": 12}
ROOM_DRAWS = 70


def draws_for(experiment: str, scenario: str) -> int:
    """The protocol's draws per (scenario, strategy) of one experiment."""
    return ROOM_DRAWS if scenario == "room" else PROTOCOL_DRAWS[experiment]


def cells_for(experiment: str, trials: int | None, seed: int = 0) -> list[Cell]:
    """The grid of one experiment; ``trials`` start/goal draws per (scenario, strategy), or the
    protocol's (:func:`draws_for`) when None."""
    out: list[Cell] = []

    def add(scenarios, strategies):
        for sc in scenarios:
            n = trials if trials is not None else draws_for(experiment, sc)
            for st in strategies:
                out.extend(Cell(experiment, sc, st, seed + t, t) for t in range(n))

    if experiment == "blockage":
        add(["warehouse-AB", "warehouse-ABE"], BLOCKAGE_PAIRS)
    elif experiment == "action":
        add([f"{sc}-sr{sr}" for sr in ("0.9", "0.2") for sc in ("warehouse-ABC", "warehouse-AB", "warehouse-BC")],
            ACTION_PAIRS)
    elif experiment == "sr-bias":
        unbiased = [f"warehouse-ABC-sr{sr}" for sr in ("0.9", "0.5", "0.2")]
        biased = [f"warehouse-ABC-est{e}-sr{r}" for e in ("0.9", "0.5", "0.2") for r in ("0.9", "0.5", "0.2") if e != r]
        add(unbiased + biased, ["namounc", "namounc_no_action_unc"])
    elif experiment == "overall":
        add(["room"] + WAREHOUSE + ALL_BLOCKED, ALL_STRATEGIES)
    else:
        raise ValueError(f"unknown experiment {experiment!r}")
    return out


def experiment_scenarios(experiment: str) -> list[str]:
    """The scenarios of an experiment's grid (of every experiment for ``all``), in grid order."""
    names = ["blockage", "action", "sr-bias", "overall"] if experiment == "all" else [experiment]
    return list(dict.fromkeys(c.scenario for name in names for c in cells_for(name, 1)))


def done_keys(path: Path) -> set[tuple]:
    """Missions already in ``results.csv``."""
    if not path.exists():
        return set()
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is not None and list(reader.fieldnames) != FIELDS:
            raise SystemExit(f"namo-bench: {path} has the columns {reader.fieldnames}, this version writes "
                             f"{FIELDS}: resume it with the version that wrote it, or start a new --out")
        return {(r["experiment"], r["scenario"], r["strategy"], r["seed"], r["trial"]) for r in reader}


#: a local worker's way to the driver (set in each pool process by :func:`_init_worker`)
_ROWS = None


def _init_worker(rows) -> None:
    global _ROWS
    limit_malloc_arenas()  # before the worker's threads: its missions run one after another
    _ROWS = rows


def _run_chunk(args: tuple[list[Cell], str, str | None]) -> list[dict]:
    """A local worker: :func:`iter_cells`, each row sent to the driver as its mission ends (a
    reaper stops the robot process if the pool terminates the worker, as on Ctrl-C)."""
    from namo_bt.bench.reaper import Reaper

    rows = []
    try:
        with Reaper():
            for row in iter_cells(*args):
                if _ROWS is not None:
                    _ROWS.put(row)
                rows.append(row)
    except Exception as e:  # noqa: BLE001 - every error goes to the driver, re-raised
        raise sendable(e) from None
    return rows


def sendable(e: Exception) -> Exception:
    """``e`` if the driver can rebuild it from its pickle, else a ``RuntimeError`` with its type and
    message: multiprocessing's result thread dies on an exception that does not unpickle (one
    whose ``__init__`` wants more than its ``args``), and the driver would then wait for good."""
    try:
        pickle.loads(pickle.dumps(e))  # in memory, our own bytes: what the pool is about to do
    except Exception:  # noqa: BLE001 - whatever stops the rebuild would stop the pool
        return RuntimeError(f"{type(e).__name__}: {e}")
    return e


class Rows:
    """The driver's side of the rows: appends each new one to ``results.csv`` and says so.

    Args:
        path: ``results.csv``
    """

    def __init__(self, path: Path):
        self.path = path
        self.written: set[tuple] = set()

    def add(self, row: dict) -> None:
        key = tuple(str(row[k]) for k in ("experiment", "scenario", "strategy", "seed", "trial"))
        if key in self.written:  # the same row by the queue and by the chunk's result
            return
        self.written.add(key)
        _append(self.path, row)
        print(f"  {row['experiment']} {row['scenario']} {row['strategy']} seed {row['seed']}: "
              f"{'ok' if row['success'] else 'FAIL'} {float(row['mission_time']):.1f} s", flush=True)


def _run_local(chunks: list[list[Cell]], out: Path, estimator_config: str | None, rows: Rows,
               progress) -> None:
    """Local processes (spawned), one robot process each; rows come back through a queue."""
    import queue

    ctx = multiprocessing.get_context("spawn")
    sent = ctx.Queue()
    with ctx.Pool(len(chunks), initializer=_init_worker, initargs=(sent,)) as pool:
        job = pool.map_async(_run_chunk, [(c, str(out), estimator_config) for c in chunks])
        last = time.monotonic()
        while not job.ready():
            try:
                rows.add(sent.get(timeout=1.0))
            except queue.Empty:
                pass
            if time.monotonic() - last >= 10.0:
                progress()
                last = time.monotonic()
        while True:  # what is still in the queue, also when a worker failed
            try:
                rows.add(sent.get(timeout=0.2))
            except queue.Empty:
                break
        for chunk_rows in job.get():  # re-raises a worker's exception
            for row in chunk_rows:
                rows.add(row)


def _append(path: Path, row: dict) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        w.writerow(row)


def run_experiment(experiment: str, out: Path, trials: int | None, workers: int, seed: int = 0,
                   strategies: list[str] | None = None, estimator_config: str | None = None,
                   scenarios: list[str] | None = None, backend: str = "local",
                   ray_address: str | None = None) -> list[dict]:
    """Run what ``results.csv`` does not have yet, then write ``summary.md`` and the plots.

    ``strategies`` / ``scenarios`` keep only those of the grid; ``estimator_config`` is every
    mission's ``estimators.yaml`` (a parameter sweep writes each value to its own ``out``).
    ``backend`` ``local`` runs ``workers`` processes here; ``ray`` runs the chunks as Ray tasks
    (:mod:`namo_bt.bench.ray_backend`) on a local Ray instance of ``workers`` CPUs, or on the
    cluster at ``ray_address``; missions lost there for good raise :class:`MissionsLost` after
    the summary is written."""
    out.mkdir(parents=True, exist_ok=True)
    names = ["blockage", "action", "sr-bias", "overall"] if experiment == "all" else [experiment]
    todo = []
    have = done_keys(out / "results.csv")
    for name in names:
        todo += [c for c in cells_for(name, trials, seed) if c.key() not in have
                 and (strategies is None or c.strategy in strategies)
                 and (scenarios is None or c.scenario in scenarios)]
    started, total = time.monotonic(), len(todo)
    print(f"namo-bench {experiment}: {total} missions to run ({len(have)} already in "
          f"{out / 'results.csv'}), {workers} workers" + (", on Ray" if backend == "ray" else ""), flush=True)
    lost: list[Cell] = []
    if todo:
        rows = Rows(out / "results.csv")

        def progress() -> None:
            _progress(out / "results.csv", len(have), total, started)

        if backend == "ray":
            from namo_bt.bench.ray_backend import run_on_ray

            lost = run_on_ray(todo, out.resolve(), estimator_config, workers, ray_address, rows.add, progress)
        else:
            chunks = [todo[i::workers] for i in range(workers) if todo[i::workers]]
            _run_local(chunks, out, estimator_config, rows, progress)
    elapsed = time.monotonic() - started
    if total:
        _log_run(out, experiment, total - len(lost), elapsed)
    rows_all = read_results(out / "results.csv") if (out / "results.csv").exists() else []
    write_summary(out, rows_all, elapsed)
    if experiment == "all":
        from namo_bt.bench.results_doc import write_results_doc

        doc = out.resolve().parent / "docs" / "results.md"
        write_results_doc(doc, rows_all, run_minutes(out), "namo-bench all"
                          + (f" --trials {trials}" if trials is not None else "") + f" --workers {workers}"
                          + (f" --seed {seed}" if seed else ""), results=out)
        print(f"namo-bench all: wrote {doc} and its figures", flush=True)
    if lost:
        raise MissionsLost(lost)
    return rows_all


class MissionsLost(RuntimeError):
    """Missions that had no row after every attempt (``cells``); a rerun resumes them."""

    def __init__(self, cells: list[Cell]):
        self.cells = cells
        names = ", ".join(f"{c.experiment} {c.scenario} {c.strategy} seed {c.seed}" for c in cells[:10])
        super().__init__(f"{len(cells)} missions lost after every attempt: {names}"
                         + (" ..." if len(cells) > 10 else ""))


def _log_run(out: Path, experiment: str, missions: int, elapsed: float) -> None:
    """Append this invocation's wall time to ``runs.jsonl`` (a resumed run adds up)."""
    import json

    with open(out / "runs.jsonl", "a") as f:
        f.write(json.dumps({"experiment": experiment, "missions": missions, "elapsed_s": round(elapsed, 1),
                            "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n")


def run_minutes(out: Path) -> float | None:
    """Wall time [min] of the invocations that ran missions into ``out`` (``runs.jsonl``)."""
    import json

    path = out / "runs.jsonl"
    if not path.exists():
        return None
    runs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return sum(r["elapsed_s"] for r in runs if r["missions"] > 0) / 60.0


def _progress(path: Path, before: int, total: int, started: float) -> None:
    done = len(done_keys(path)) - before
    if done <= 0:
        return
    rate = (time.monotonic() - started) / done
    left = rate * (total - done)
    bar = "#" * int(30 * done / total)
    print(f"[{bar:<30}] {done}/{total} missions, about {left / 60:.1f} min left", flush=True)


def read_results(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def write_summary(out: Path, rows: list[dict], elapsed: float) -> None:
    """``summary.md``: per experiment and environment, every strategy's mean ± std, 95% CI,
    failures, and the paper's number; box plots beside it."""
    from namo_bt.bench.results_doc import boxes, ci95, paired

    minutes = run_minutes(out)
    took = elapsed / 60 if minutes is None else minutes
    lines = ["# namo-bench results", "", f"Missions: {len(rows)}; the runs that made them took {took:.1f} min.",
             "Failures count as 300 s, as in the paper.", ""]
    by: dict[tuple[str, str], dict[str, list[dict]]] = {}
    for r in rows:
        by.setdefault((r["experiment"], r["scenario"]), {}).setdefault(r["strategy"], []).append(r)
    for (exp, sc), strategies in sorted(by.items()):
        lines += [f"## {exp}: {sc}", "", "| strategy | n | mean ± std [s] | 95% CI | failures | paper |",
                  "|---|---|---|---|---|---|"]
        for st, rs in sorted(strategies.items()):
            t = np.array([float(r["mission_time"]) for r in rs])
            fails = sum(1 for r in rs if r["success"] in ("0", 0, False))
            lines.append(f"| {st} | {len(t)} | {t.mean():.1f} ± {t.std(ddof=1) if len(t) > 1 else 0:.1f} | "
                         f"± {ci95(t):.1f} | {fails} | {PAPER.get((exp, sc, st), '')} |")
        by_seed = {st: {int(r["seed"]): float(r["mission_time"]) for r in rs} for st, rs in strategies.items()}
        if "namounc" in strategies:
            for st in sorted(strategies):
                if st in ("namounc", "informed"):
                    continue
                mean, half, p, n = paired(by_seed["namounc"], by_seed[st])
                if n >= 2:
                    lines.append(f"\nnamounc vs {st}: mean paired difference {mean:+.1f} s "
                                 f"(95% CI ± {half:.1f}, n = {n}), paired t-test p = {p:.3g}")
        lines.append("")
        boxes(out / f"{exp}_{sc}.png", f"{exp}: {sc}", {sc: {st: list(v.values()) for st, v in sorted(by_seed.items())}},
              rotate=True)
    (out / "summary.md").write_text("\n".join(lines) + "\n")
