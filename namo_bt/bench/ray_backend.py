"""``namo-bench EXPERIMENT --backend ray``: the missions as Ray tasks, here or on a cluster.

Each chunk of missions is one Ray task (one CPU) that starts its own robot process on the
loopback of the node it runs on (:func:`namo_bt.bench.worker.iter_cells`, Zenoh multicast
scouting off, so missions on one node never hear each other) and yields each mission's row as
the mission ends; the driver writes ``results.csv`` as rows arrive, as on the local backend. A
task that fails or whose worker or node is lost has its missions without a row resubmitted as a
new task (preferring another node), at most :data:`RETRIES` times; what is still missing then is
reported and left for a rerun to resume.

Without ``--ray-address`` the driver starts a Ray instance of ``--workers`` CPUs on 127.0.0.1
only (no dashboard); with ``auto`` or ``ray://host:port`` it joins a running cluster and splits
the missions into as many chunks as the cluster has CPUs (at least ``--workers``). Ray Client
(``ray://``) cannot stream a task's results, so there a chunk's rows come at its end and chunks
hold at most :data:`CLIENT_CHUNK` missions. Ray is imported only here, so the local backend
does not need it.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

INSTALL = "pip install -e '.[cluster]'"
#: times a chunk's missing missions are resubmitted after its task failed or was lost
RETRIES = 2
#: most missions in a chunk through Ray Client (``ray://``), whose tasks cannot stream rows
CLIENT_CHUNK = 4


class RayMissing(RuntimeError):
    """``--backend ray`` without Ray installed."""


class RayUnreachable(RuntimeError):
    """No Ray cluster at the address given, or a local instance that did not start."""


def import_ray(address: str | None):
    """Ray, imported; a local instance (``address`` None) listens on 127.0.0.1 only.

    Raises :class:`RayMissing` naming the install command."""
    if address is None:
        # Ray resolves "127.0.0.1" to the host's address and listens on every interface unless
        # told it runs single-node; read when ray is first imported
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError as e:
        raise RayMissing(f"--backend ray needs Ray, which is not installed ({e}): {INSTALL}") from None
    return ray


def _ray_chunk(cells, out_dir: str, estimator_config: str | None):
    """The Ray task: where it runs, then each mission's row (``("start", info)``, ``("row", row)``)."""
    import ray

    from namo_bt.bench.worker import iter_cells
    from namo_bt.bench.reaper import Reaper

    yield ("start", {"host": socket.gethostname(), "pid": os.getpid(),
                     "node": ray.get_runtime_context().get_node_id()})
    Path(out_dir, "logs").mkdir(parents=True, exist_ok=True)
    with open(Path(out_dir, "logs", f"reaper-{os.getpid()}.log"), "a") as log, Reaper(log):
        for row in iter_cells(cells, out_dir, estimator_config):
            yield ("row", row)


def _ray_chunk_rows(cells, out_dir: str, estimator_config: str | None) -> tuple[dict, list[dict]]:
    """The Ray task through Ray Client (``ray://``), which cannot stream: where it ran and the
    chunk's rows at its end."""
    where: dict = {}
    rows = []
    for kind, item in _ray_chunk(cells, out_dir, estimator_config):
        if kind == "start":
            where = item
        else:
            rows.append(item)
    return where, rows


@dataclass
class Chunk:
    """A chunk of missions in flight.

    Args:
        cells: its missions
        attempt: 0 for the first try, then 1, 2, ...
        avoid: the node id of the previous attempt's failure (preferred not to run there again)
    """

    cells: list
    attempt: int = 0
    avoid: str | None = None
    where: dict = field(default_factory=dict)
    done: set = field(default_factory=set)

    def missing(self) -> list:
        return [c for c in self.cells if c.key() not in self.done]


def _first(cells: list) -> str:
    c = cells[0]
    return f"from {c.scenario} {c.strategy} seed {c.seed}"


def _key(row: dict) -> tuple:
    return tuple(str(row[k]) for k in ("experiment", "scenario", "strategy", "seed", "trial"))


def run_on_ray(todo: list, out: Path, estimator_config: str | None, workers: int, address: str | None,
               on_row: Callable[[dict], None], progress: Callable[[], None],
               retries: int = RETRIES) -> list:
    """Run ``todo`` (cells) as Ray tasks; ``on_row`` gets every row as it arrives, ``progress``
    is called every 10 s. Returns the cells that had no row after ``retries`` resubmissions.
    ``ray.shutdown`` runs on every path."""
    ray = import_ray(address)
    begun = time.monotonic()
    try:
        try:
            if address is None:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                         logging_level=logging.WARNING)
            else:
                ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
        except (ConnectionError, TimeoutError, RuntimeError, ValueError) as e:
            raise RayUnreachable((f"cannot reach Ray at {address}" if address else "cannot start a local Ray instance")
                                 + ": "
                                 f"{str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__}") from None
        cpus = int(ray.cluster_resources().get("CPU", workers))
        slots = workers if address is None else max(workers, cpus)
        streaming = not (address or "").startswith("ray://")
        if not streaming:  # rows come at a task's end: smaller chunks, so fewer wait or are redone
            slots = max(slots, -(-len(todo) // CLIENT_CHUNK))
        nodes = [n["NodeID"] for n in ray.nodes() if n.get("Alive")]
        print(f"namo-bench: Ray {ray.__version__} at {ray.get_runtime_context().gcs_address}, "
              f"{len(nodes)} nodes, {cpus} CPUs, ready in {time.monotonic() - begun:.1f} s; "
              f"{min(slots, len(todo))} chunks", flush=True)
        return _drive(ray, todo, out, estimator_config, slots, on_row, progress, retries, streaming)
    finally:
        ray.shutdown()


def _drive(ray, todo, out, estimator_config, slots, on_row, progress, retries, streaming=True) -> list:
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    task = ray.remote(num_cpus=1, max_retries=0)(_ray_chunk if streaming else _ray_chunk_rows)

    def submit(chunk: Chunk):
        options = {}
        if chunk.avoid is not None:
            others = [n["NodeID"] for n in ray.nodes() if n.get("Alive") and n["NodeID"] != chunk.avoid]
            if others:  # soft: wherever Ray can when that node is busy or goes too
                options["scheduling_strategy"] = NodeAffinitySchedulingStrategy(
                    others[chunk.attempt % len(others)], soft=True)
        return task.options(**options).remote(chunk.cells, str(out), estimator_config)

    def started(chunk: Chunk, where: dict) -> None:
        chunk.where = where
        n = len(chunk.cells)
        print(f"namo-bench: {n} mission{'s' if n != 1 else ''} ({_first(chunk.cells)}) on {where['host']}, "
              f"worker pid {where['pid']}" + (f", attempt {chunk.attempt + 1}" if chunk.attempt else ""),
              flush=True)

    def arrived(chunk: Chunk, row: dict) -> None:
        chunk.done.add(_key(row))
        on_row(row)

    chunks = [Chunk(todo[i::slots]) for i in range(slots) if todo[i::slots]]
    running = {submit(c): c for c in chunks}
    lost: list = []
    last = time.monotonic()
    while running:
        ready, _ = ray.wait(list(running), num_returns=1, timeout=1.0)
        for ref in ready:
            chunk = running.pop(ref)
            try:
                if streaming:
                    kind, item = ray.get(next(ref))
                else:
                    where, rows = ray.get(ref)
            except StopIteration:
                continue  # the task ended: every row came
            except ray.exceptions.RayError as e:
                lost += _resubmit(chunk, e, retries, submit, running)
                continue
            if not streaming:
                started(chunk, where)
                for row in rows:
                    arrived(chunk, row)
            elif kind == "start":
                started(chunk, item)
                running[ref] = chunk
            else:
                arrived(chunk, item)
                running[ref] = chunk
        if time.monotonic() - last >= 10.0:
            progress()
            last = time.monotonic()
    return lost


def _resubmit(chunk: Chunk, error, retries: int, submit, running: dict) -> list:
    """Resubmit the missions of a failed chunk that have no row; returns them when out of tries."""
    missing = chunk.missing()
    where = chunk.where or {}
    place = f"worker pid {where.get('pid', '?')} on {where.get('host', '?')}"
    reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    if not missing:
        return []
    if chunk.attempt >= retries:
        print(f"namo-bench: {len(missing)} missions of {place} lost after {chunk.attempt + 1} attempts "
              f"({type(error).__name__}: {reason})", flush=True)
        return missing
    again = Chunk(missing, chunk.attempt + 1, avoid=where.get("node"))
    print(f"namo-bench: {place} failed ({type(error).__name__}: {reason}); retrying its "
          f"{len(missing)} missions without a row (attempt {again.attempt + 1} of {retries + 1}): "
          + ", ".join(f"{c.scenario} {c.strategy} seed {c.seed}" for c in missing), flush=True)
    running[submit(again)] = again
    return []
