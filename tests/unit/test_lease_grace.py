"""The robot keeps a lease through its holder's outage (issue 29, part 2): while the holder's
liveliness token is gone for less than ``link.grace``, other claims are refused unless they
take the robot over; the holder coming back re-claims the same lease with the same token; past
the grace the lease lapses as before; a holder that releases the robot keeps no grace.

The authority is tested as it is, on a clock the test moves (no Zenoh, no process).
"""

from __future__ import annotations

import json

from namo_bt.config import RobotConfig
from namo_bt.failures import Failure
from namo_bt.transport import protocol as P
from sim.authority import Authority


class Clock:
    """The grace's clock, moved by the test [s]."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _authority(grace: float = 3.0):
    alive: set[str] = set()
    changes: list[str] = []
    clock = Clock()
    auth = Authority(lambda t: t in alive, lambda what: changes.append(what) or len(changes),
                     grace=grace, clock=clock)
    return auth, alive, changes, clock


def _claim(auth: Authority, alive: set[str], token: str, take_over: bool = False) -> dict:
    alive.add(token)
    return json.loads(auth.claim(P.encode_claim(f"executive {token}", token, take_over), 0.0))


def test_the_default_grace_is_three_seconds_and_exit_3_is_link_lost():
    assert RobotConfig().link.grace == 3.0
    assert Failure.LINK_LOST.exit_code == 3 and Failure.ROBOT_LOST.exit_code == 3


def test_a_lease_is_kept_through_the_grace_and_renewed_by_its_holder():
    auth, alive, changes, clock = _authority()
    first = _claim(auth, alive, "tok-a")
    alive.discard("tok-a")
    auth.token_gone("tok-a")
    clock.now += 2.9
    auth.expire()
    assert auth.current is not None and auth.current.lease == first["lease"]
    refused = _claim(auth, alive, "tok-b")
    assert refused["ok"] is False and refused["holder"] == "executive tok-a"
    assert 0.0 < refused["grace_left"] <= 0.1 + 1e-9
    again = _claim(auth, alive, "tok-a")  # back: the same token, the same lease and key
    assert again["ok"] and again["lease"] == first["lease"] and again["command_key"] == first["command_key"]
    assert auth.current.gone_since is None and changes[-1] == "renewed"
    assert auth.counts["renewed"] == 1 and auth.counts["lapsed"] == 0


def test_past_the_grace_the_lease_lapses_and_another_may_claim():
    auth, alive, changes, clock = _authority()
    _claim(auth, alive, "tok-a")
    alive.discard("tok-a")
    auth.token_gone("tok-a")
    clock.now += 3.0
    auth.expire()
    assert auth.current is None and changes[-1] == "lapsed"
    assert _claim(auth, alive, "tok-b")["ok"]


def test_take_over_during_the_grace_and_a_token_back_by_itself():
    auth, alive, changes, clock = _authority()
    _claim(auth, alive, "tok-a")
    auth.token_gone("tok-a")
    auth.token_back("tok-a")  # the link came back before any re-claim
    clock.now += 10.0
    auth.expire()
    assert auth.current is not None and auth.current.token == "tok-a"
    alive.discard("tok-a")
    auth.token_gone("tok-a")
    taken = _claim(auth, alive, "tok-b", take_over=True)
    assert taken["ok"] and taken["previous"] == "executive tok-a"


def test_without_a_grace_the_lease_lapses_at_once():
    auth, alive, changes, clock = _authority(grace=0.0)
    _claim(auth, alive, "tok-a")
    auth.token_gone("tok-a")
    assert auth.current is None and changes[-1] == "lapsed"


def test_a_release_by_the_holder_lapses_at_once_and_a_stranger_cannot_release():
    auth, alive, changes, clock = _authority()
    grant = P.decode_grant(_claim(auth, alive, "tok-a"))
    body = P.encode_json({"lease": grant.lease})
    assert json.loads(auth.release(body, P.sign(b"x" * 32, body)))["ok"] is False
    assert auth.current is not None
    assert json.loads(auth.release(body, P.sign(grant.command_key, body)))["ok"] is True
    assert auth.current is None
    assert _claim(auth, alive, "tok-b")["ok"]


def test_every_grant_tells_the_latest_goal_statuses_read_after_the_change():
    """A holder back from an outage learns how its goal ended (its status put was lost with
    the link); the statuses are read after ``on_change``, which may have canceled the goal."""
    alive: set[str] = set()
    clock = Clock()
    told = [{"goal_id": "load-1", "state": "running", "reason": "", "stamp": 1.0}]

    def on_change(what: str) -> int:
        if what != "renewed":  # a new lease cancels the goal running (sim/namo_wire.py)
            told[-1] = {**told[-1], "state": "canceled", "reason": "canceled by request", "stamp": 2.0}
        return 1

    auth = Authority(lambda t: t in alive, on_change, grace=3.0, clock=clock, statuses=lambda: list(told))
    first = _claim(auth, alive, "tok-a")
    assert first["statuses"][-1]["state"] == "canceled"
    told.append({"goal_id": "load-2", "state": "running", "reason": "", "stamp": 3.0})
    auth.token_gone("tok-a")
    told[-1] = {**told[-1], "state": "succeeded", "stamp": 4.0}  # ended in the outage
    again = _claim(auth, alive, "tok-a")
    assert again["lease"] == first["lease"]
    assert P.decode_grant(again).statuses[-1] == {"goal_id": "load-2", "state": "succeeded", "reason": "",
                                                  "stamp": 4.0}


class _QuietWire:
    """A wire that opens nothing: the link's own handling of what a wire feeds it."""

    name, robot, streams, lockstep, can_rejoin, sensing_key = "fake", "robot0", ("pose", "scan", "markers"), None, False, None

    def open(self, link, claim_timeout: float) -> None:
        """Nothing to declare."""

    def close(self, timeout) -> None:
        """Nothing to close."""


def test_the_link_keeps_told_statuses_newest_and_drops_malformed_ones():
    from namo_bt.transport.link import GoalHandle, RobotLink

    link = RobotLink(_QuietWire())
    handle = GoalHandle("load", "load-2", True)
    link.on_status({"goal_id": "load-2", "state": "running", "reason": "", "stamp": 3.0})
    link.on_statuses("claim status", [{"goal_id": "load-2", "state": "succeeded", "reason": "", "stamp": 4.0},
                                      {"goal_id": "load-3", "state": "lost"}, "junk"])
    assert link.goal_status(handle)["state"] == "succeeded"
    assert link.dropped[("claim status", "malformed")] == 2
    # an older status told later does not undo the newer one
    link.on_statuses("claim status", [{"goal_id": "load-2", "state": "running", "reason": "", "stamp": 3.5}])
    assert link.goal_status(handle)["state"] == "succeeded"
