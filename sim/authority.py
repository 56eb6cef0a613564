"""Command authority of the robot process: one executive commands the robot at a time.

An executive declares the liveliness token ``authority/holder/<token>`` and claims the robot
on ``authority/claim``. The robot grants a lease (an id, a fresh secret command key) bound to
that token: the lease lives while the token lives, so a dead holder's lease lapses within its
Zenoh lease (``kill -9``: milliseconds). A claim while another live executive holds the robot is
refused naming the holder, unless it asks to take the robot over. Commands authenticate with
HMAC-SHA256 under the lease's command key (the Zenoh attachment); anything else is refused and
counted: ``no_lease`` (names no lease), ``foreign`` (names another lease, or its signature does
not verify). The robot signs all it publishes with one sensing key per process, handed to every
executive it grants a lease to.

No PyBullet and no Zenoh here: :mod:`sim.server` feeds it requests and liveliness changes on
its main thread.
"""

from __future__ import annotations

import logging
import secrets
from dataclasses import dataclass
from typing import Callable

from namo_bt.transport import protocol as P

log = logging.getLogger("namo-sim")

LEASE_BYTES = 8  # lease ids are 16 hex digits: public, they name a lease in commands
KEY_BYTES = 32


@dataclass
class Lease:
    """The robot's current holder: lease id, command key, liveliness token, name, robot clock
    at the grant [s], and how many of its own commands were refused as stale (it watches this
    in ``diagnostics``: a robot that refuses its commands does not obey it)."""

    lease: str
    key: bytes
    token: str
    holder: str
    since: float
    stale: int = 0


class Authority:
    """Who may command the robot now.

    Args:
        token_alive: asks Zenoh whether the liveliness token ``authority/holder/<token>``
            is present now (the server's bounded liveliness query)
        on_change: called after every grant, take-over and lapse (the server stops the base,
            cancels a running goal and publishes ``diagnostics`` at once); returns the seq of
            that ``diagnostics``
    """

    def __init__(self, token_alive: Callable[[str], bool], on_change: Callable[[str], int]):
        self.token_alive = token_alive
        self.on_change = on_change
        self.sensing_key = secrets.token_bytes(KEY_BYTES)
        self.current: Lease | None = None
        self.counts = {"granted": 0, "refused": 0, "taken_over": 0, "lapsed": 0}

    # ----------------------------------------------------------------- claims

    def claim(self, payload: bytes, stamp: float, published: dict[str, int] | None = None) -> bytes:
        """Handle an ``authority/claim`` request at robot time ``stamp`` [s]; the reply payload.
        ``published``: per sensing key, the seq of its next message (told to the claimant)."""
        try:
            req = P.decode_claim(payload)
        except P.DecodeError as exc:
            self.counts["refused"] += 1
            return P.error_reply(f"bad claim: {exc.reason}")
        if not self.token_alive(req["token"]):
            self.counts["refused"] += 1
            return P.error_reply(f"claim refused: no liveliness token {P.HOLDER_TOKEN}/{req['token']} "
                                 "(declare it before claiming)")
        previous = ""
        cur = self.current
        if cur is not None and cur.token != req["token"]:
            # the holder may have gone a moment ago without the robot having heard of it yet
            # (a bench worker's previous mission): ask Zenoh, never refuse on a stale belief
            if self.token_alive(cur.token):
                if not req["take_over"]:
                    self.counts["refused"] += 1
                    log.warning("claim by %s refused: held by %s since t=%.2f s",
                                req["holder"], cur.holder, cur.since)
                    return P.error_reply(f"the robot is held by {cur.holder} since t={cur.since:.2f} s",
                                         holder=cur.holder, since=cur.since)
                previous = cur.holder
                self.counts["taken_over"] += 1
            else:
                self.counts["lapsed"] += 1
        self.current = Lease(secrets.token_hex(LEASE_BYTES), secrets.token_bytes(KEY_BYTES),
                             req["token"], req["holder"], stamp)
        self.counts["granted"] += 1
        log.warning("lease %s granted to %s at t=%.2f s%s", self.current.lease, req["holder"], stamp,
                    f" (taken over from {previous})" if previous else "")
        announce = self.on_change("taken over" if previous else "granted")
        return P.encode_grant(P.Grant(self.current.lease, self.current.key, self.sensing_key,
                                      stamp, previous, announce, dict(published or {})))

    def token_gone(self, token: str) -> None:
        """A holder token vanished: the lease bound to it lapses."""
        cur = self.current
        if cur is not None and cur.token == token:
            log.warning("lease %s of %s lapsed: its liveliness token went", cur.lease, cur.holder)
            self.current = None
            self.counts["lapsed"] += 1
            self.on_change("lapsed")

    # --------------------------------------------------------------- commands

    def check(self, payload: bytes, mac: bytes | None) -> str | None:
        """None when ``payload`` is a command of the current holder (its signature verifies
        under the lease's key), else the reason it is refused: ``no_lease`` or ``foreign``."""
        cur = self.current
        if cur is not None and P.verify(cur.key, payload, mac):
            return None
        return "foreign" if P.lease_of(payload) is not None else "no_lease"

    def held_by_other(self, payload: bytes, mac: bytes | None) -> str | None:
        """For requests open to anyone while nobody holds the robot (``sim/step``,
        ``sim/reset``): None when allowed, else why not."""
        cur = self.current
        if cur is None or P.verify(cur.key, payload, mac):
            return None
        return f"the robot is held by {cur.holder} since t={cur.since:.2f} s"

    def as_dict(self) -> dict:
        """The ``authority`` block of ``diagnostics``."""
        cur = self.current
        return {"lease": cur.lease if cur else None, "holder": cur.holder if cur else None,
                "since": cur.since if cur else None, "stale": cur.stale if cur else 0, **self.counts}
