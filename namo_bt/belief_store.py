"""Learned load success rates that outlive a mission: Beta counts in SQLite, never lost.

Each load attempt updates, in one transaction, the counts of that MO (by marker id) and of its
class (every MO here is of class ``mo``). A newly seen MO starts from its own counts if it was
loaded in an earlier mission, else from its class's, else from the scenario's prior: the paper's
``p_a^0 ~ Beta(alpha, beta)`` from prior trials, then ``Beta(alpha + s, beta + f)``.

The database runs in WAL mode, so a killed executive loses no committed attempt. What can go
wrong, and what the store does (each said in a message to ``report``, an event of the mission):

- **corrupt** (``SQLITE_CORRUPT``, ``SQLITE_NOTADB``, a failed ``PRAGMA integrity_check``): the
  file is moved aside (``<name>.corrupt-<stamp>``), never silently replaced, and a new one starts
  from the priors;
- **locked** by another process: waited for (:data:`OPEN_WAIT`), then the mission runs from the
  priors and nothing is set aside: a lock is not corruption;
- **read-only** or unreachable (file, folder or a folder that cannot be created): the mission
  runs from the priors, nothing is set aside, nothing crashes;
- **a write fails** (a lock or a read-only file during the mission): it is retried at the next
  attempt and at the end; meanwhile the counts live in memory, and attempts still unsaved at
  the end go to ``beliefs-unsaved.json`` in the run directory (:func:`merge_unsaved` applies
  such a file to a database later);
- **a bad row** (alpha or beta not a finite positive number: ``inf``, text): that row alone is
  moved to the table ``beliefs_set_aside`` and the MO starts from its class or the prior.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sqlite3
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable


def default_state_dir() -> Path:
    """``$NAMO_STATE``, else ``$XDG_STATE_HOME/namo-bt``, else ``~/.local/state/namo-bt``."""
    if os.environ.get("NAMO_STATE"):
        return Path(os.environ["NAMO_STATE"])
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "namo-bt"


log = logging.getLogger("namo_bt.belief_store")

SCHEMA = """
CREATE TABLE IF NOT EXISTS beliefs (
    key TEXT PRIMARY KEY,          -- 'marker:<id>' or 'class:<name>'
    alpha REAL NOT NULL CHECK (alpha > 0),
    beta REAL NOT NULL CHECK (beta > 0),
    attempts INTEGER NOT NULL DEFAULT 0,
    updated REAL NOT NULL          -- wall-clock seconds since the epoch
);
CREATE TABLE IF NOT EXISTS beliefs_set_aside (
    key TEXT, alpha, beta, attempts, updated,  -- the row as it was (no types: it was bad)
    problem TEXT, set_aside REAL
);
"""
DEFAULT_CLASS = "mo"
UNSAVED_FILE = "beliefs-unsaved.json"
#: [s, wall clock] how long a locked database is waited for when the mission starts
OPEN_WAIT = 3.0
#: [s, wall clock] how long one write waits for a lock during a mission (the tick loop waits
#: with it: in lockstep the robot clock waits too, in realtime the robot's watchdog stops it)
WRITE_WAIT = 1.0
#: [s, wall clock] how long the last write, at the end of the mission, waits for a lock
CLOSE_WAIT = 3.0
_RETRY_PAUSE = 0.05  # [s] between tries of an operation that found the database busy

# SQLite's primary result codes (the low byte of an extended code)
_CORRUPT = {sqlite3.SQLITE_CORRUPT, sqlite3.SQLITE_NOTADB}
_BUSY = {sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED}

Report = Callable[[str, str], None]  # (event kind, message)


class Corrupt(sqlite3.DatabaseError):
    """The database is readable but fails its integrity check."""


def problem_kind(exc: BaseException) -> str:
    """``"corrupt"``, ``"busy"`` (locked by another connection) or ``"unavailable"`` (read-only,
    cannot be opened, I/O error, anything else): only the first is a reason to set a file
    aside."""
    if isinstance(exc, Corrupt):
        return "corrupt"
    code = getattr(exc, "sqlite_errorcode", None)
    if code is None:
        return "unavailable"
    code &= 0xFF
    if code in _CORRUPT:
        return "corrupt"
    if code in _BUSY:
        return "busy"
    return "unavailable"


def counts_problem(alpha: Any, beta: Any) -> str:
    """Why a row's counts cannot be used ("" when they can): Beta counts are finite positive
    numbers. SQLite's ``CHECK (alpha > 0)`` lets ``inf`` and any text through."""
    for name, value in (("alpha", alpha), ("beta", beta)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{name} is not a number ({value!r})"
        if not math.isfinite(value) or value <= 0:
            return f"{name} is not a finite positive number ({value!r})"
    return ""


@dataclass(frozen=True)
class Attempt:
    """One load attempt's outcome, as it is written (or kept until it can be)."""

    marker_id: int
    success: bool
    prior: tuple[float, float]
    mo_class: str
    stamp: float  # wall-clock seconds since the epoch


def _marker_key(marker_id: int) -> str:
    return f"marker:{int(marker_id)}"


def _class_key(mo_class: str) -> str:
    return f"class:{mo_class}"


def _retry_busy(operation: Callable[[float], Any], wait: float) -> Any:
    """Run ``operation(timeout)`` until it does not find the database busy, for at most ``wait``
    seconds; the last error is raised. SQLite's busy handler (the timeout) covers most waits,
    but not all: a lock upgrade and WAL recovery return busy at once."""
    deadline = time.monotonic() + wait
    while True:
        try:
            return operation(max(deadline - time.monotonic(), 0.0))
        except sqlite3.Error as exc:
            if problem_kind(exc) != "busy" or time.monotonic() >= deadline:
                raise
        time.sleep(_RETRY_PAUSE)


def _connect(path: Path, timeout: float) -> sqlite3.Connection:
    """Open, check and prepare the database; raises :class:`sqlite3.Error` (or :class:`Corrupt`).

    A read-only database is found out here, by a write that is rolled back, rather than at the
    first load of the mission."""
    db = sqlite3.connect(path, timeout=timeout, isolation_level=None)
    try:
        ok = db.execute("PRAGMA integrity_check").fetchone()
        if not ok or ok[0] != "ok":
            raise Corrupt(f"integrity check: {ok}")
        db.execute("PRAGMA journal_mode=WAL")
        db.execute("PRAGMA synchronous=FULL")
        db.executescript(SCHEMA)
        db.execute("SELECT key, alpha, beta, attempts FROM beliefs LIMIT 1").fetchall()
        db.execute("BEGIN IMMEDIATE")
        try:
            db.execute("INSERT INTO beliefs_set_aside (key) VALUES ('write test')")
        finally:
            db.execute("ROLLBACK")
    except BaseException:
        db.close()
        raise
    return db


class BeliefStore:
    """Beta counts per MO and per class in ``<state_dir>/beliefs.sqlite``.

    Never raises for the state of the database: whatever goes wrong is said through ``report``
    and in :meth:`summary`, and the counts of the mission's attempts are kept (in the database,
    else in memory and at :meth:`close` in ``beliefs-unsaved.json``).

    Args:
        state_dir: the folder of the database (created if missing)
        report: called with ``(event kind, message)`` for each problem (``state_set_aside``,
            ``state_unavailable``, ``state_row_set_aside``, ``state_write_failed``,
            ``state_unsaved``)
        open_wait: how long a locked database is waited for [s, wall clock]
        write_wait: how long one write waits for a lock [s, wall clock]
    """

    FILE = "beliefs.sqlite"

    def __init__(self, state_dir: str | Path, report: Report | None = None, *,
                 open_wait: float = OPEN_WAIT, write_wait: float = WRITE_WAIT):
        self.dir = Path(state_dir)
        self.path = self.dir / self.FILE
        self._report = report
        self.write_wait = write_wait
        self.set_aside: Path | None = None
        self.rows_set_aside: list[str] = []
        self.problems: list[str] = []
        self.from_priors = False  # the database could not be used: the mission runs from the priors
        self.pending: list[Attempt] = []  # attempts not in the database yet
        self.memory: dict[str, tuple[float, float]] = {}  # counts of the keys pending attempts touched
        self.unsaved_file: Path | None = None
        self._bad: set[str] = set()  # keys of bad rows that could not be set aside
        self._write_failed = False
        self._moved: list[tuple[str, str]] = []  # rows a write transaction set aside
        self.db: sqlite3.Connection | None = self._open(open_wait)
        if self.db is not None:
            self._check_rows()

    # ---------------------------------------------------------------------------- opening

    def _say(self, kind: str, message: str, level: int = logging.WARNING) -> None:
        self.problems.append(message)
        log.log(level, message)
        if self._report is not None:
            self._report(kind, message)

    def _open(self, wait: float) -> sqlite3.Connection | None:
        """The database, or None (said why) when the mission must run from the priors."""
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            return self._unavailable(f"cannot create the state folder {self.dir} ({exc.strerror})")
        try:
            return _retry_busy(lambda timeout: _connect(self.path, timeout), wait)
        except sqlite3.Error as exc:
            kind = problem_kind(exc)
            if kind == "busy":
                return self._unavailable(f"{self.path} is locked by another process (waited {wait:.1f} s)")
            if kind == "unavailable":
                return self._unavailable(f"{self.path} cannot be opened for writing ({exc})")
            return self._set_corrupt_aside(exc, wait)

    def _unavailable(self, why: str) -> sqlite3.Connection | None:
        """No database for this mission (said why): the priors, attempts kept in memory."""
        self.from_priors = True
        self._say("state_unavailable", f"{why}; starting from the priors, nothing set aside, "
                  "this mission's attempts kept in memory and in the run directory")
        return None

    def _set_corrupt_aside(self, exc: BaseException, wait: float) -> sqlite3.Connection | None:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        aside = self.path.with_name(f"{self.FILE}.corrupt-{stamp}")
        try:
            self.path.rename(aside)
            for suffix in ("-wal", "-shm"):
                side = self.path.with_name(self.FILE + suffix)
                if side.exists():
                    side.rename(aside.with_name(aside.name + suffix))
        except OSError as err:
            return self._unavailable(f"{self.path}: corrupt belief database ({exc}) that cannot be "
                                     f"moved aside ({err.strerror})")
        self.set_aside = aside
        self._say("state_set_aside", f"{self.path}: corrupt belief database ({exc}); moved to "
                  f"{aside} and starting from the priors", logging.ERROR)
        try:
            return _retry_busy(lambda timeout: _connect(self.path, timeout), wait)
        except sqlite3.Error as err:
            return self._unavailable(f"{self.path}: a new belief database cannot be made ({err})")

    def _check_rows(self) -> None:
        """Validate every row once at the start, so that a bad one is said at once."""
        assert self.db is not None
        try:
            rows = self.db.execute("SELECT key FROM beliefs").fetchall()
        except sqlite3.Error as exc:
            self._say("state_unavailable", f"{self.path}: the rows cannot be read ({exc})")
            return
        for (key,) in rows:
            self._counts(key)

    # ---------------------------------------------------------------------------- reading

    def _read_row(self, key: str) -> tuple[Any, ...] | None:
        """The database row of ``key`` (None: none, or the database cannot be read now)."""
        if self.db is None or key in self._bad:
            return None
        try:
            return self.db.execute("SELECT alpha, beta, attempts, updated FROM beliefs WHERE key = ?",
                                   (key,)).fetchone()
        except sqlite3.Error as exc:
            self._say("state_unavailable", f"{self.path}: {key} cannot be read ({exc}); using its "
                      "class or the prior")
            return None

    def _counts(self, key: str) -> tuple[float, float] | None:
        """Counts of ``key``: those in memory, else a valid database row's, else None. A bad row
        is set aside (or, if it cannot be, ignored for this mission)."""
        if key in self.memory:
            return self.memory[key]
        row = self._read_row(key)
        if row is None:
            return None
        problem = counts_problem(row[0], row[1])
        if not problem:
            return float(row[0]), float(row[1])
        self._set_row_aside(key, row, problem)
        return None

    def _set_row_aside(self, key: str, row: tuple[Any, ...], problem: str) -> None:
        assert self.db is not None
        try:
            self.db.execute("BEGIN IMMEDIATE")
            try:
                self._move_row(key, row, problem)
                self.db.execute("COMMIT")
            except BaseException:
                self.db.execute("ROLLBACK")
                raise
        except sqlite3.Error as exc:
            self._bad.add(key)
            self._say("state_row_set_aside", f"{self.path}: row {key} ignored for this mission: {problem}; "
                      f"it cannot be set aside ({exc})")
            return
        self.rows_set_aside.append(key)
        self._say("state_row_set_aside", f"{self.path}: row {key} set aside to beliefs_set_aside: "
                  f"{problem}; the others are kept")

    def _move_row(self, key: str, row: tuple[Any, ...], problem: str) -> None:
        """Inside a transaction: ``key``'s row into ``beliefs_set_aside``, out of ``beliefs``."""
        assert self.db is not None
        self.db.execute("INSERT INTO beliefs_set_aside (key, alpha, beta, attempts, updated, problem, set_aside) "
                        "VALUES (?, ?, ?, ?, ?, ?, ?)", (key, *row, problem, time.time()))
        self.db.execute("DELETE FROM beliefs WHERE key = ?", (key,))

    def belief(self, marker_id: int, prior: tuple[float, float],
               mo_class: str = DEFAULT_CLASS) -> tuple[float, float]:
        """(alpha, beta) for an MO: its own counts, else its class's, else ``prior``."""
        for key in (_marker_key(marker_id), _class_key(mo_class)):
            counts = self._counts(key)
            if counts is not None:
                return counts
        return float(prior[0]), float(prior[1])

    def learned(self) -> list[tuple[str, float, float, int]]:
        """Every (key, alpha, beta, attempts) learned in earlier missions (``marker:<id>``,
        ``class:<name>``); none when the mission runs from the priors."""
        if self.db is None:
            return []
        try:
            rows = self.db.execute("SELECT key, alpha, beta, attempts FROM beliefs ORDER BY key").fetchall()
        except sqlite3.Error as exc:  # said by the reads that matter; this list is information
            log.info("listing the learned beliefs: %s", exc)
            return []
        return [(str(k), float(a), float(b), int(n)) for k, a, b, n in rows
                if not counts_problem(a, b) and k not in self._bad]

    # ---------------------------------------------------------------------------- writing

    def record(self, marker_id: int, success: bool, prior: tuple[float, float],
               mo_class: str = DEFAULT_CLASS) -> tuple[float, float]:
        """One load attempt's outcome, for the MO and its class in one transaction; returns the
        MO's new (alpha, beta). A write that fails keeps the attempt in memory (and says so
        once); it is retried with the next attempt and at :meth:`close`."""
        da, db_ = (1.0, 0.0) if success else (0.0, 1.0)
        start = self.belief(marker_id, prior, mo_class)
        cls = self._counts(_class_key(mo_class)) or (float(prior[0]), float(prior[1]))
        mine = (start[0] + da, start[1] + db_)
        self.memory[_marker_key(marker_id)] = mine
        self.memory[_class_key(mo_class)] = (cls[0] + da, cls[1] + db_)
        self.pending.append(Attempt(int(marker_id), bool(success), (float(prior[0]), float(prior[1])),
                                    mo_class, time.time()))
        if self.flush(self.write_wait):
            return self.belief(marker_id, prior, mo_class)
        return mine

    def flush(self, wait: float) -> bool:
        """Write every pending attempt in one transaction; True when none is left pending."""
        if not self.pending:
            return True
        if self.db is None:
            return False
        try:
            _retry_busy(self._write_pending, wait)
        except sqlite3.Error as exc:
            if not self._write_failed:
                self._write_failed = True
                self._say("state_write_failed", f"{self.path}: load attempt not saved ({exc}); kept "
                          "in memory, retried at the next attempt and at the end of the mission")
            return False
        self.pending.clear()
        self.memory.clear()  # the database holds them now (with any other process's counts)
        return True

    def _write_pending(self, timeout: float) -> None:
        assert self.db is not None
        self.db.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
        self.db.execute("BEGIN IMMEDIATE")
        self._moved = []
        try:
            for attempt in self.pending:
                self._apply(attempt)
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        for key, problem in self._moved:
            self.rows_set_aside.append(key)
            self._bad.discard(key)
            self._say("state_row_set_aside", f"{self.path}: row {key} set aside to beliefs_set_aside: "
                      f"{problem}; the others are kept")

    def _apply(self, a: Attempt) -> None:
        """Inside the write transaction: add one attempt to its MO's and its class's rows (a new
        MO row starts from the class's counts, else the prior), setting a bad row aside."""
        da, db_ = (1.0, 0.0) if a.success else (0.0, 1.0)
        rows: dict[str, tuple[float, float, int] | None] = {}
        for key in (_marker_key(a.marker_id), _class_key(a.mo_class)):
            assert self.db is not None
            row = self.db.execute("SELECT alpha, beta, attempts, updated FROM beliefs WHERE key = ?",
                                  (key,)).fetchone()
            problem = counts_problem(row[0], row[1]) if row is not None else ""
            if problem:  # went bad since it was read (another process): aside, as on a read
                self._move_row(key, row, problem)
                self._moved.append((key, problem))
                row = None
            count = row[2] if row is not None and isinstance(row[2], int) else 0
            rows[key] = None if row is None else (float(row[0]), float(row[1]), count)
        prior = (a.prior[0], a.prior[1], 0)
        cls = rows[_class_key(a.mo_class)] or prior
        mine = rows[_marker_key(a.marker_id)] or (cls[0], cls[1], 0)
        for key, (alpha, beta, attempts) in ((_marker_key(a.marker_id), mine), (_class_key(a.mo_class), cls)):
            assert self.db is not None
            self.db.execute(
                "INSERT INTO beliefs (key, alpha, beta, attempts, updated) VALUES (?, ?, ?, ?, ?) "
                "ON CONFLICT(key) DO UPDATE SET alpha = excluded.alpha, beta = excluded.beta, "
                "attempts = excluded.attempts, updated = excluded.updated",
                (key, alpha + da, beta + db_, attempts + 1, a.stamp))

    # ---------------------------------------------------------------------------- the end

    def close(self, unsaved: str | Path | None = None) -> dict:
        """Write what is pending (waiting :data:`CLOSE_WAIT` for a lock; a database that could
        not be used at the start is tried once more), else put it in ``unsaved`` (a JSON file,
        typically ``<run>/beliefs-unsaved.json``); close the database; return :meth:`summary`.
        Safe to call twice."""
        if self.pending and self.db is None and not self.set_aside:
            try:  # the lock may have gone since the start
                self.db = _retry_busy(lambda timeout: _connect(self.path, timeout), CLOSE_WAIT)
            except sqlite3.Error as exc:
                log.info("%s still cannot be used: %s", self.path, exc)
        if self.pending and not self.flush(CLOSE_WAIT) and unsaved is not None:
            self._write_unsaved(Path(unsaved))
        elif self.pending:
            log.error("%s: %d load attempts not saved", self.path, len(self.pending))
        if self.db is not None:
            self.db.close()
            self.db = None
        return self.summary()

    def _write_unsaved(self, path: Path) -> None:
        data = {"database": str(self.path), "problems": self.problems,
                "attempts": [asdict(a) for a in self.pending],
                "counts": {k: list(v) for k, v in sorted(self.memory.items())}}
        try:
            path.write_text(json.dumps(data, indent=2) + "\n")
        except OSError as exc:
            self._say("state_unsaved", f"{len(self.pending)} load attempts not saved to {self.path} "
                      f"nor to {path} ({exc.strerror}): {data['attempts']}", logging.ERROR)
            return
        self.unsaved_file = path
        self._say("state_unsaved", f"{len(self.pending)} load attempts not saved to {self.path}; "
                  f"written to {path} (python -m namo_bt.belief_store merge {path} applies them)")

    def summary(self) -> dict:
        """What happened to the store, for ``report.json`` (``belief_store``)."""
        return {"database": str(self.path), "from_priors": self.from_priors,
                "set_aside": None if self.set_aside is None else str(self.set_aside),
                "rows_set_aside": list(self.rows_set_aside), "unsaved_attempts": len(self.pending),
                "unsaved_file": None if self.unsaved_file is None else str(self.unsaved_file),
                "problems": list(self.problems)}


def merge_unsaved(unsaved: str | Path, state_dir: str | Path) -> int:
    """Apply the attempts of a ``beliefs-unsaved.json`` to the database in ``state_dir``, in
    one transaction, and rename it ``<name>.merged``; returns how many. Raises
    :class:`RuntimeError` if they cannot be written."""
    data = json.loads(Path(unsaved).read_text())
    attempts = [Attempt(int(a["marker_id"]), bool(a["success"]), (float(a["prior"][0]), float(a["prior"][1])),
                        str(a["mo_class"]), float(a["stamp"])) for a in data["attempts"]]
    store = BeliefStore(state_dir)
    store.pending.extend(attempts)
    summary = store.close()
    if summary["unsaved_attempts"]:
        raise RuntimeError(f"not merged: {'; '.join(summary['problems'])}")
    # so that a second merge of the same file cannot count its attempts twice
    Path(unsaved).rename(Path(unsaved).with_name(Path(unsaved).name + ".merged"))
    return len(attempts)


def main(argv: list[str] | None = None) -> int:
    """``python -m namo_bt.belief_store merge RUN/beliefs-unsaved.json [--state DIR]``."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m namo_bt.belief_store",
                                 description="Apply a run's unsaved load attempts to the belief database.")
    sub = ap.add_subparsers(dest="command", required=True)
    merge = sub.add_parser("merge", help="apply a beliefs-unsaved.json")
    merge.add_argument("file", type=Path)
    merge.add_argument("--state", type=Path, default=default_state_dir())
    args = ap.parse_args(argv)
    try:
        n = merge_unsaved(args.file, args.state)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        print(f"namo_bt.belief_store: {args.file}: {exc}", file=sys.stderr)
        return 2
    print(f"merged {n} load attempts into {args.state / BeliefStore.FILE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
