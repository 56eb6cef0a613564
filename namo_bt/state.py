"""Learned load success rates that outlive a mission: Beta counts in SQLite.

Each load attempt updates, in one transaction, the counts of that MO (by marker id) and of its
class (every MO here is of class ``mo``). A newly seen MO starts from its own counts if it was
loaded in an earlier mission, else from its class's, else from the scenario's prior: the paper's
``p_a^0 ~ Beta(alpha, beta)`` from prior trials, then ``Beta(alpha + s, beta + f)``.

The database runs in WAL mode, so a killed executive loses no committed attempt. A database that
cannot be opened or fails ``PRAGMA integrity_check`` is reported and moved aside
(``<name>.corrupt-<stamp>``), never silently replaced.
"""

from __future__ import annotations

import logging
import sqlite3
import time
from pathlib import Path

log = logging.getLogger("namo_bt.state")

SCHEMA = """
CREATE TABLE IF NOT EXISTS beliefs (
    key TEXT PRIMARY KEY,          -- 'marker:<id>' or 'class:<name>'
    alpha REAL NOT NULL CHECK (alpha > 0),
    beta REAL NOT NULL CHECK (beta > 0),
    attempts INTEGER NOT NULL DEFAULT 0,
    updated REAL NOT NULL          -- wall-clock seconds since the epoch
);
"""
DEFAULT_CLASS = "mo"


class BeliefStore:
    """Beta counts per MO and per class in ``<state_dir>/beliefs.sqlite``.

    Args:
        state_dir: the folder of the database (created if missing)
        report: called with a message when a corrupt database was set aside
    """

    FILE = "beliefs.sqlite"

    def __init__(self, state_dir: str | Path, report=None):
        self.dir = Path(state_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / self.FILE
        self.set_aside: Path | None = None
        try:
            self.db = self._open()
        except sqlite3.DatabaseError as exc:
            stamp = time.strftime("%Y%m%d-%H%M%S")
            self.set_aside = self.path.with_name(f"{self.FILE}.corrupt-{stamp}")
            self.path.rename(self.set_aside)
            for suffix in ("-wal", "-shm"):
                side = self.path.with_name(self.FILE + suffix)
                if side.exists():
                    side.rename(self.set_aside.with_name(self.set_aside.name + suffix))
            message = (f"{self.path}: corrupt belief database ({exc}); moved to "
                       f"{self.set_aside} and starting from the priors")
            log.error(message)
            if report is not None:
                report(message)
            self.db = self._open()

    def _open(self) -> sqlite3.Connection:
        db = sqlite3.connect(self.path, timeout=5.0, isolation_level=None)
        try:
            ok = db.execute("PRAGMA integrity_check").fetchone()
            if not ok or ok[0] != "ok":
                raise sqlite3.DatabaseError(f"integrity check: {ok}")
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("PRAGMA synchronous=FULL")
            db.executescript(SCHEMA)
            db.execute("SELECT key, alpha, beta, attempts FROM beliefs LIMIT 1").fetchall()
        except sqlite3.DatabaseError:
            db.close()
            raise
        return db

    def belief(self, marker_id: int, prior: tuple[float, float],
               mo_class: str = DEFAULT_CLASS) -> tuple[float, float]:
        """(alpha, beta) for an MO: its own counts, else its class's, else ``prior``."""
        for key in (f"marker:{int(marker_id)}", f"class:{mo_class}"):
            row = self.db.execute("SELECT alpha, beta FROM beliefs WHERE key = ?", (key,)).fetchone()
            if row is not None:
                return float(row[0]), float(row[1])
        return float(prior[0]), float(prior[1])

    def record(self, marker_id: int, success: bool, prior: tuple[float, float],
               mo_class: str = DEFAULT_CLASS) -> tuple[float, float]:
        """One load attempt's outcome, for the MO and its class in one transaction; returns the
        MO's new (alpha, beta)."""
        now = time.time()
        da, db_ = (1.0, 0.0) if success else (0.0, 1.0)
        with_class = f"class:{mo_class}"
        self.db.execute("BEGIN IMMEDIATE")
        try:
            start = self.belief(marker_id, prior, mo_class)
            for key, (a0, b0) in ((f"marker:{int(marker_id)}", start),
                                  (with_class, self._row(with_class, prior))):
                self.db.execute(
                    "INSERT INTO beliefs (key, alpha, beta, attempts, updated) VALUES (?, ?, ?, 1, ?) "
                    "ON CONFLICT(key) DO UPDATE SET alpha = alpha + ?, beta = beta + ?, "
                    "attempts = attempts + 1, updated = ?",
                    (key, a0 + da, b0 + db_, now, da, db_, now))
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        return self.belief(marker_id, prior, mo_class)

    def _row(self, key: str, prior: tuple[float, float]) -> tuple[float, float]:
        row = self.db.execute("SELECT alpha, beta FROM beliefs WHERE key = ?", (key,)).fetchone()
        return (float(row[0]), float(row[1])) if row is not None else (float(prior[0]), float(prior[1]))

    def close(self) -> None:
        self.db.close()
