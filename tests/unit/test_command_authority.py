"""The robot side refuses a command that its holder did not sign.

One executive commands the robot at a time: its commands carry its lease and an HMAC under the
lease's secret key (``sim/authority.py``). A command without that signature (a stranger on the
network, a copied lease, a replayed signature) must never move the robot or start an action.
The authority is tested as it is; the namo wire's handlers are the real ones on a server built
without Zenoh or PyBullet (``Server.__new__``, ``NamoWire.__new__``), with a stand-in simulator that records what
reaches it. The end-to-end floods over Zenoh are in ``tests/test_authority.py``.
"""

from __future__ import annotations

import json
import secrets
from types import SimpleNamespace

from namo_bt.transport import protocol as P
from namo_sim.authority import Authority
from namo_sim.namo_wire import NamoWire
from namo_sim.server import Request, Server


def _held() -> tuple[Authority, P.Grant]:
    """An authority whose robot an executive holds, and that executive's grant."""
    authority = Authority(token_alive=lambda token: True, on_change=lambda what: 0)
    reply = authority.claim(P.encode_claim("executive", "token1"), 0.0)
    return authority, P.decode_grant(json.loads(reply))


def _cmd(seq: int, lease: str | None) -> bytes:
    return P.encode_cmd_vel(P.CmdVel(seq, 0.5, 0.0, lease))


def test_only_a_command_signed_with_the_lease_key_is_taken():
    authority, grant = _held()
    payload = _cmd(1, grant.lease)
    assert authority.check(payload, P.sign(grant.command_key, payload)) is None
    assert authority.check(payload, None) == "foreign"  # the holder's lease, unsigned
    assert authority.check(payload, P.sign(secrets.token_bytes(32), payload)) == "foreign"
    assert authority.check(payload, P.sign(grant.sensing_key, payload)) == "foreign"
    other = _cmd(2, grant.lease)  # a signature copied off the wire onto another command
    assert authority.check(other, P.sign(grant.command_key, payload)) == "foreign"
    assert authority.check(_cmd(3, None), None) == "no_lease"


def test_with_nobody_holding_the_robot_every_command_is_refused():
    authority = Authority(token_alive=lambda token: True, on_change=lambda what: 0)
    payload = _cmd(1, "0123456789abcdef")
    assert authority.check(payload, P.sign(secrets.token_bytes(32), payload)) == "foreign"
    assert authority.check(_cmd(2, None), None) == "no_lease"


def _server() -> tuple[NamoWire, SimpleNamespace, P.Grant]:
    """The real server's handlers on a held authority and a simulator that records."""
    authority, grant = _held()
    sim = SimpleNamespace(cmds=[], goals_started=[], stamp=0.0,
                          counters=SimpleNamespace(cmd_vel={"accepted": 0, "stale": 0, "foreign": 0, "no_lease": 0},
                                                   goals={"foreign": 0, "no_lease": 0},
                                                   queries={"foreign": 0, "errors": 0}))
    sim.on_cmd_vel = sim.cmds.append
    sim.goal = lambda action, payload: sim.goals_started.append(action) or P.encode_goal_reply(True, "g1")
    server = Server.__new__(Server)
    server.sim, server.lockstep = sim, True
    wire = NamoWire.__new__(NamoWire)  # the namo wire's real handlers, on no Zenoh session
    wire.server, wire.authority = server, authority
    return wire, sim, grant


def test_an_unsigned_cmd_vel_never_reaches_the_base():
    server, sim, grant = _server()
    unsigned, stranger = _cmd(1, grant.lease), _cmd(2, None)
    server._on_cmd_request(Request("cmd", None, unsigned, None))
    server._on_cmd_request(Request("cmd", None, stranger, None))
    assert sim.cmds == []
    assert sim.counters.cmd_vel["foreign"] == 1 and sim.counters.cmd_vel["no_lease"] == 1
    signed = _cmd(3, grant.lease)
    server._on_cmd_request(Request("cmd", None, signed, P.sign(grant.command_key, signed)))
    assert sim.cmds == [signed]


def test_an_unsigned_action_goal_is_refused_and_never_started():
    server, sim, grant = _server()
    goal = P.encode_load_goal(7, grant.lease)
    req = Request("goal", "load", goal, None)
    server._on_goal(req)
    reply = P.decode_goal_reply(req.reply)
    assert not reply["accepted"] and "foreign" in reply["reason"] and "executive" in reply["reason"]
    assert sim.goals_started == [] and sim.counters.goals["foreign"] == 1
    req = Request("goal", "load", goal, P.sign(grant.command_key, goal))
    server._on_goal(req)
    assert P.decode_goal_reply(req.reply)["accepted"] and sim.goals_started == ["load"]


def test_an_unsigned_step_is_refused_while_an_executive_holds_the_robot():
    server, sim, _ = _server()
    req = Request("step", None, P.encode_json({"dt": 0.1}), None)
    server._on_step(req)
    reply = json.loads(req.reply)
    assert reply["ok"] is False and "held by executive" in reply["error"]
    assert sim.counters.queries["foreign"] == 1
