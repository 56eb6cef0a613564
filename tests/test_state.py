"""Learned success rates persist in SQLite: per MO with a class fallback, one transaction per
attempt, nothing lost when the executive is killed, a corrupt database set aside and reported."""

from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import textwrap

from namo_bt.mission import MissionOptions, run_mission
from namo_bt.state import BeliefStore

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
        from namo_bt.state import BeliefStore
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
