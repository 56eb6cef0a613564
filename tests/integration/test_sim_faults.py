"""Fault injection in the robot process: lossy, duplicating, reordering sensing, and a hung
manipulator. Missions still reach the goal; a load that never reports times out on the robot
clock and the tree goes on."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from simclient import SimClient
from namo_sim.faults import FaultInjector, FaultSpecError, parse_faults

from namo_bt.transport import protocol as P
from namo_bt.mission import MissionOptions, run_mission
from namo_bt.robot_process import start_robot_process
from namo_bt.belief_store import BeliefStore


def test_fault_spec_parsing():
    assert parse_faults("drop=0.1,dup=0.01,mute-actions") == {
        "drop": 0.1, "dup": 0.01, "reorder": 0.0, "mute_actions": True}
    for bad in ("drop=2", "lose=0.1", "drop=x", "drop=0.6,dup=0.6"):
        with pytest.raises(FaultSpecError):
            parse_faults(bad)
    r = subprocess.run([str(Path(sys.executable).with_name("namo-sim")), "--faults", "drop=7"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "drop" in r.stderr and "Traceback" not in r.stderr


def test_injector_rates_and_the_last_sent_seq():
    inj = FaultInjector(parse_faults("drop=0.1,dup=0.01,reorder=0.01"), seed=3)
    sent = []
    for i in range(20000):
        inj.send("state/pose", str(i).encode(), i, sent.append)
    n = 20000
    assert abs(inj.counts["dropped"] / n - 0.1) < 0.01
    assert abs(inj.counts["duplicated"] / n - 0.01) < 0.004
    assert abs(inj.counts["reordered"] / n - 0.01) < 0.004
    seqs = [int(x) for x in sent]
    assert max(seqs) == inj.take_step_sent()["state/pose"]
    assert any(b < a for a, b in zip(seqs, seqs[1:], strict=False)), "some messages come late"
    inj.send("actions/load/status", b"s", -1, sent.append)
    assert sent[-1] == b"s", "only sensing is faulty"
    assert set(sent) <= {str(i).encode() for i in range(n)} | {b"s"}, "payloads are never changed"


def test_without_faults_every_message_goes_out_once_in_order():
    inj = FaultInjector(parse_faults(None), seed=3)
    sent = []
    for i in range(100):
        inj.send("sensors/scan", str(i).encode(), i, sent.append)
    assert sent == [str(i).encode() for i in range(100)]
    assert inj.take_step_sent() == {"sensors/scan": 99} and inj.take_step_sent() == {}


def _drive_and_record(extra: list[str]) -> tuple[list[dict], list]:
    """Step a lockstep room robot 4 s with one command sequence; the step replies and the
    poses received."""
    with start_robot_process("room", seed=3, extra_args=extra) as robot:
        c = SimClient(robot.endpoint)
        try:
            replies = []
            for i in range(80):
                c.cmd(0.3, 0.2 if i < 40 else -0.2)
                replies.append(c.get(P.SIM_STEP, P.encode_step(0.05, c.seq)))
            c.wait_stamp(P.TRUTH_POSE, 4.0)
            return replies, c.all(P.POSE)
        finally:
            c.close()


def test_faults_change_delivery_not_payloads():
    """With --faults the step replies have the production form (statuses included) and every
    pose that arrives is one production published, byte for byte the same values."""
    clean_replies, clean_poses = _drive_and_record([])
    faulty_replies, faulty_poses = _drive_and_record(["--faults", "drop=0.3,dup=0.1,reorder=0.1"])
    for a, b in zip(clean_replies, faulty_replies, strict=True):
        assert set(a) == set(b) == {"schema", "ok", "stamp", "last", "statuses"}
        assert a["stamp"] == b["stamp"] and a["statuses"] == b["statuses"]
        assert all(b["last"][k] <= a["last"][k] for k in b["last"]), "last names a message sent"
    assert faulty_poses and all(p in clean_poses for p in faulty_poses)
    assert len({p.seq for p in faulty_poses}) < len({p.seq for p in clean_poses}), "some were dropped"


@pytest.mark.parametrize("scenario,seed", [("warehouse-AB", 2), ("room", 1)])
def test_missions_reach_the_goal_over_a_lossy_link(tmp_path, scenario, seed):
    with start_robot_process(scenario, seed=seed, extra_args=["--faults", "drop=0.1,dup=0.01,reorder=0.01"]) as robot:
        result = run_mission(MissionOptions(scenario=scenario, seed=seed, connect=robot.endpoint,
                                            out=tmp_path / "run", quiet=True))
    assert result.report["success"], result.report["reason"]
    dropped = result.report["dropped_messages"]
    assert any(k.endswith(("duplicate", "reordered")) for k in dropped), dropped


def test_a_load_that_never_reports_times_out_and_the_tree_goes_on(tmp_path):
    # the room: removal is the only way, so loads are tried
    state = tmp_path / "state"
    with start_robot_process("room", seed=1, extra_args=["--faults", "mute-actions"]) as robot:
        result = run_mission(MissionOptions(scenario="room", seed=1, connect=robot.endpoint,
                                            out=tmp_path / "run", quiet=True, state=state))
    events = [json.loads(line) for line in (result.out / "events.jsonl").read_text().splitlines()]
    loads = [e for e in events if e["event"] == "load"]
    assert len(loads) >= 5 and all(e["reason"] == "timeout" and not e["success"] for e in loads)
    # a hung manipulator says nothing of how well the MO loads: not learned, here or on disk
    assert not any(e["learned"] for e in loads)
    assert len({(e["alpha"], e["beta"]) for e in loads}) == 1, "the belief did not move"
    assert BeliefStore(state).belief(7, (1.0, 1.0)) == (1.0, 1.0), "nothing stored: no row of the MO or its class"
    assert not result.report["success"]
    gaps = [b["stamp"] - a["stamp"] for a, b in zip(loads, loads[1:], strict=False)]
    assert all(g >= 30.0 for g in gaps), "each attempt waited its 30 s on the robot clock"
    later = [e for e in events if e["t"] > loads[-1]["t"] and e["event"] in ("plan", "decision", "mission_end")]
    assert later, "the tree went on after the timeouts"
