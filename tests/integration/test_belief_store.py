"""Learned success rates persist in SQLite: per MO with a class fallback, one transaction per
attempt, nothing lost when the executive is killed, a corrupt database set aside and reported;
a locked or read-only one waited for, not set aside, its attempts kept; bad rows set aside alone."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from namo_bt.mission import MissionOptions, run_mission
from namo_bt.belief_store import UNSAVED_FILE, BeliefStore, counts_problem, merge_unsaved

PRIOR = (7.0, 3.0)


def test_counts_per_mo_with_a_class_fallback_survive_a_reopen(tmp_path):
    store = BeliefStore(tmp_path)
    assert store.belief(4, PRIOR) == PRIOR
    assert store.record(4, True, PRIOR) == (8.0, 3.0)
    assert store.record(4, False, PRIOR) == (8.0, 4.0)
    store.close()
    again = BeliefStore(tmp_path)
    assert again.belief(4, PRIOR) == (8.0, 4.0)
    assert again.belief(9, PRIOR) == (8.0, 4.0), "an unseen MO starts from its class"
    assert again.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_killing_the_writer_between_attempts_loses_none(tmp_path):
    script = textwrap.dedent(f"""
        import os, signal
        from namo_bt.belief_store import BeliefStore
        s = BeliefStore({str(tmp_path)!r})
        for i in range(25):
            s.record(3, i % 5 != 0, {PRIOR!r})
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    r = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert r.returncode == -signal.SIGKILL
    alpha, beta = BeliefStore(tmp_path).belief(3, PRIOR)
    assert (alpha - PRIOR[0], beta - PRIOR[1]) == (20.0, 5.0)


def test_a_corrupt_database_is_reported_and_set_aside(tmp_path):
    (tmp_path / BeliefStore.FILE).write_bytes(b"this is not an sqlite database" * 100)
    messages = []
    store = BeliefStore(tmp_path, report=lambda kind, message: messages.append((kind, message)))
    assert store.set_aside is not None and store.set_aside.exists()
    assert store.set_aside.read_bytes().startswith(b"this is not")
    (kind, message), = messages
    assert kind == "state_set_aside" and "corrupt" in message and str(store.set_aside) in message
    assert store.belief(1, PRIOR) == PRIOR
    store.record(1, True, PRIOR)
    assert sqlite3.connect(tmp_path / BeliefStore.FILE).execute("SELECT COUNT(*) FROM beliefs").fetchone()[0] == 2


def test_a_second_mission_starts_from_what_the_first_learned(tmp_path):
    state = tmp_path / "state"
    first = run_mission(MissionOptions(scenario="room", seed=1, out=tmp_path / "a", quiet=True, state=state))
    attempts = first.report["load_attempts"]
    assert attempts >= 1
    learned = BeliefStore(state).belief(7, PRIOR)
    assert sum(learned) - sum(PRIOR) == attempts
    assert first.report["mos"]["7"]["alpha"] == learned[0]
    second = run_mission(MissionOptions(scenario="room", seed=1, out=tmp_path / "b", quiet=True, state=state))
    final = BeliefStore(state).belief(7, PRIOR)
    assert sum(final) - sum(learned) == second.report["load_attempts"]


# ------------------------------------------------------------------ locks, permissions, bad rows
# Real SQLite locks: another process holds the database (BEGIN EXCLUSIVE, in WAL mode a write
# lock that readers pass; with locking_mode=EXCLUSIVE one that readers do not pass either).
# Real permissions: chmod, and when the tests run as root (where chmod stops nothing) the
# immutable attribute (chattr +i), which stops root too.


@contextlib.contextmanager
def _held(path, readers_too: bool):
    """Another process holds ``path`` locked (writers, and with ``readers_too`` readers) until
    the block ends."""
    code = textwrap.dedent(f"""
        import sqlite3, sys
        db = sqlite3.connect({str(path)!r}, isolation_level=None)
        if {readers_too!r}:
            db.execute("PRAGMA locking_mode=EXCLUSIVE")
        db.execute("BEGIN EXCLUSIVE")
        db.execute("UPDATE beliefs SET attempts = attempts")
        print("held", flush=True)
        sys.stdin.read()  # until the test closes it
    """)
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        yield
    finally:
        holder.stdin.close()
        holder.wait(timeout=10)


def _seeded(state, attempts=((4, True), (4, False), (4, True))) -> tuple[float, float]:
    store = BeliefStore(state)
    for marker, ok in attempts:
        store.record(marker, ok, PRIOR)
    counts = store.belief(4, PRIOR)
    store.close()
    return counts


def _rows(state) -> dict:
    db = sqlite3.connect(state / BeliefStore.FILE)
    try:
        return {k: (a, b) for k, a, b in db.execute("SELECT key, alpha, beta FROM beliefs")}
    finally:
        db.close()


def _collector():
    said = []
    return said, lambda kind, message: said.append((kind, message))


def test_a_database_locked_at_start_up_is_waited_for_and_not_set_aside(tmp_path):
    state, run = tmp_path / "state", tmp_path / "run"
    run.mkdir()
    learned = _seeded(state)
    before = _rows(state)
    said, report = _collector()
    with _held(state / BeliefStore.FILE, readers_too=True):
        t0 = time.monotonic()
        store = BeliefStore(state, report=report, open_wait=0.5)
        waited = time.monotonic() - t0
        assert 0.5 <= waited < 3.0, f"a bounded wait, {waited:.2f} s"
        assert store.from_priors and store.set_aside is None
        assert [k for k, _ in said] == ["state_unavailable"] and "locked" in said[0][1]
        assert store.belief(4, PRIOR) == PRIOR, "from the priors"
        assert store.record(4, False, PRIOR) == (PRIOR[0], PRIOR[1] + 1)
        assert store.record(4, True, PRIOR) == (PRIOR[0] + 1, PRIOR[1] + 1)
        summary = store.close(run / UNSAVED_FILE)  # still locked: into the run directory
    assert sorted(p.name for p in state.iterdir() if "corrupt" in p.name) == []
    assert _rows(state) == before, "the counts of earlier missions are intact"
    assert summary["unsaved_attempts"] == 2 and summary["unsaved_file"] == str(run / UNSAVED_FILE)
    unsaved = json.loads((run / UNSAVED_FILE).read_text())
    assert [a["success"] for a in unsaved["attempts"]] == [False, True]
    assert merge_unsaved(run / UNSAVED_FILE, state) == 2
    assert _rows(state)["marker:4"] == (learned[0] + 1, learned[1] + 1), "prior counts + every attempt"
    with pytest.raises(FileNotFoundError):
        merge_unsaved(run / UNSAVED_FILE, state)  # merged once only


def test_a_lock_gone_by_the_end_of_the_mission_loses_nothing(tmp_path):
    state = tmp_path / "state"
    learned = _seeded(state)
    with _held(state / BeliefStore.FILE, readers_too=True):
        store = BeliefStore(state, open_wait=0.2)
        store.record(4, True, PRIOR)
    summary = store.close(tmp_path / UNSAVED_FILE)
    assert summary["unsaved_attempts"] == 0 and not (tmp_path / UNSAVED_FILE).exists()
    assert summary["from_priors"], "the mission itself ran from the priors"
    assert _rows(state)["marker:4"] == (learned[0] + 1, learned[1])


def test_a_write_locked_during_the_mission_is_kept_and_retried(tmp_path):
    state = tmp_path / "state"
    learned = _seeded(state)
    said, report = _collector()
    store = BeliefStore(state, report=report, write_wait=0.2)
    assert not store.from_priors and store.belief(4, PRIOR) == learned
    with _held(state / BeliefStore.FILE, readers_too=False):
        assert store.record(4, True, PRIOR) == (learned[0] + 1, learned[1]), "counted in memory"
        assert store.record(4, False, PRIOR) == (learned[0] + 1, learned[1] + 1)
        assert store.belief(4, PRIOR) == (learned[0] + 1, learned[1] + 1)
        assert len(store.pending) == 2
        assert [k for k, _ in said] == ["state_write_failed"], "said once"
    assert store.record(7, True, PRIOR) == (learned[0] + 2, learned[1] + 1), "a new MO from its class"
    assert store.pending == []
    rows = _rows(state)
    assert rows["marker:4"] == (learned[0] + 1, learned[1] + 1)
    assert rows["class:mo"] == (learned[0] + 2, learned[1] + 1)
    store.close()


@contextlib.contextmanager
def _read_only(path: Path):
    """``path`` (a file or a folder) cannot be written, until the block ends: by chmod, or when
    the tests run as root, whom modes do not stop, by the immutable attribute (chattr +i), which
    stops root too. Skips where neither is available."""
    if os.geteuid() != 0:
        mode = path.stat().st_mode
        path.chmod(0o555 if path.is_dir() else 0o444)
        try:
            yield
        finally:
            path.chmod(mode)
        return
    chattr = shutil.which("chattr")
    if chattr is None or subprocess.run([chattr, "+i", str(path)], capture_output=True).returncode != 0:
        pytest.skip("running as root without chattr +i on this file system: no way to make a file read-only")
    try:
        yield
    finally:
        subprocess.run([chattr, "-i", str(path)], check=True)


@pytest.mark.parametrize("what", ["file", "folder", "parent"])
def test_a_read_only_database_or_folder_runs_from_the_priors(tmp_path, what):
    state, run = tmp_path / "state", tmp_path / "run"
    run.mkdir()
    if what == "parent":
        state = tmp_path / "ro" / "state"  # cannot be created
        state.parent.mkdir()
    else:
        _seeded(state)
    before = {p.name: p.read_bytes() for p in state.iterdir()} if state.exists() else {}
    target = {"file": state / BeliefStore.FILE, "folder": state, "parent": state.parent}[what]
    said, report = _collector()
    with _read_only(target):
        store = BeliefStore(state, report=report, open_wait=0.2)
        counts = [store.belief(4, PRIOR), store.record(4, True, PRIOR), store.record(4, False, PRIOR)]
        summary = store.close(run / UNSAVED_FILE)
        after = {p.name: p.read_bytes() for p in state.iterdir()} if state.exists() else {}
    assert [k for k, _ in said][0] == "state_unavailable", said
    assert not any("corrupt" in m for _, m in said), "read-only is not corrupt"
    assert counts == [PRIOR, (PRIOR[0] + 1, PRIOR[1]), (PRIOR[0] + 1, PRIOR[1] + 1)]
    assert summary["from_priors"] and summary["set_aside"] is None
    assert summary["unsaved_attempts"] == 2
    assert len(json.loads((run / UNSAVED_FILE).read_text())["attempts"]) == 2
    assert {k: v for k, v in after.items() if not k.endswith(("-wal", "-shm"))} == before, \
        "nothing renamed, nothing written"


def test_bad_values_are_set_aside_row_by_row(tmp_path):
    _seeded(tmp_path, attempts=((1, True), (2, True), (3, False)))
    db = sqlite3.connect(tmp_path / BeliefStore.FILE, isolation_level=None)
    # SQLite's CHECK (alpha > 0) lets both through: inf > 0, and any text sorts above numbers
    db.execute("UPDATE beliefs SET alpha = ? WHERE key = 'marker:1'", (float("inf"),))
    db.execute("UPDATE beliefs SET beta = 'lots' WHERE key = 'marker:3'")
    db.close()
    good = _rows(tmp_path)["marker:2"]
    cls = _rows(tmp_path)["class:mo"]
    said, report = _collector()
    store = BeliefStore(tmp_path, report=report)
    assert sorted(store.rows_set_aside) == ["marker:1", "marker:3"]
    assert [k for k, _ in said] == ["state_row_set_aside"] * 2
    assert any("marker:3" in m and "lots" in m for _, m in said), said
    assert store.belief(2, PRIOR) == good, "the other rows are kept"
    assert store.belief(1, PRIOR) == cls == store.belief(3, PRIOR), "from the class"
    assert store.record(1, True, PRIOR) == (cls[0] + 1, cls[1])
    store.close()
    db = sqlite3.connect(tmp_path / BeliefStore.FILE)
    aside = dict(db.execute("SELECT key, problem FROM beliefs_set_aside").fetchall())
    assert set(aside) == {"marker:1", "marker:3"} and "finite" in aside["marker:1"]
    assert db.execute("SELECT beta FROM beliefs_set_aside WHERE key = 'marker:3'").fetchone() == ("lots",)


def test_a_bad_class_row_falls_back_to_the_prior(tmp_path):
    _seeded(tmp_path, attempts=((1, True),))
    db = sqlite3.connect(tmp_path / BeliefStore.FILE, isolation_level=None)
    db.execute("UPDATE beliefs SET alpha = ?, beta = 'x' WHERE key = 'class:mo'", (float("inf"),))
    db.close()
    store = BeliefStore(tmp_path)
    assert store.belief(9, PRIOR) == PRIOR
    assert store.record(9, False, PRIOR) == (PRIOR[0], PRIOR[1] + 1)
    assert _rows(tmp_path)["class:mo"] == (PRIOR[0], PRIOR[1] + 1)
    store.close()


@pytest.mark.parametrize("alpha,beta,bad", [
    (1.0, 2.0, False), (7, 3, False), (1e-9, 1e9, False),
    (float("inf"), 1.0, True), (1.0, float("-inf"), True), (float("nan"), 1.0, True),
    (0.0, 1.0, True), (1.0, -2.0, True), ("text", 1.0, True), (1.0, None, True), (True, 1.0, True),
])
def test_counts_must_be_finite_positive_numbers(alpha, beta, bad):
    assert bool(counts_problem(alpha, beta)) is bad


def test_a_mission_on_a_locked_database_keeps_its_attempts(tmp_path, capsys):
    """... and its last console line says how to save them (``namo-mission`` itself, in this
    process: its robot process is its own)."""
    from namo_bt.cli import main as mission_main

    state = tmp_path / "state"
    learned = _seeded(state, attempts=((7, True),))
    before = _rows(state)
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    try:
        with _held(state / BeliefStore.FILE, readers_too=True):
            code = mission_main(["--scenario", "room", "--seed", "1", "--out", str(tmp_path / "run"), "--quiet",
                                 "--state", str(state)])
    finally:  # namo-mission's own Ctrl-C handlers, pytest's again
        signal.signal(signal.SIGINT, handlers[0])
        signal.signal(signal.SIGTERM, handlers[1])
    assert code == 0
    result = SimpleNamespace(out=tmp_path / "run", report=json.loads((tmp_path / "run" / "report.json").read_text()))
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.strip() == (f"{result.report['load_attempts']} load attempts left unsaved: python -m "
                            f"namo_bt.belief_store merge {result.out / UNSAVED_FILE} --state {state}"), last
    report = result.report
    attempts = report["load_attempts"]
    assert attempts >= 1
    store = report["belief_store"]
    assert store["from_priors"] and store["set_aside"] is None and store["unsaved_attempts"] == attempts
    events = [json.loads(line)["event"] for line in (result.out / "events.jsonl").read_text().splitlines()]
    assert "state_unavailable" in events and "state_unsaved" in events
    assert _rows(state) == before and not list(state.glob("*corrupt*"))
    merge_unsaved(result.out / UNSAVED_FILE, state)
    final = _rows(state)["marker:7"]
    assert sum(final) - sum(learned) == attempts, "the prior counts plus every real attempt"
