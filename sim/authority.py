"""Command authority of the robot process: one executive commands the robot at a time.

An executive declares the liveliness token ``authority/holder/<token>`` and claims the robot
on ``authority/claim``. The robot grants a lease (an id, a fresh secret command key) bound to
that token: the lease lives while the token lives, so a dead holder's lease lapses within its
Zenoh lease (``kill -9``: milliseconds), plus the grace of ``robot.yaml`` ``link.grace``: a
holder whose token went may be cut off by a network outage (a Wi-Fi roam, a router's restart),
so its lease is kept that long, other claims refused unless they take the robot over, and a
holder that comes back within it re-claims the same lease with the same token. A claim while another live executive holds the robot is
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
import time
from dataclasses import dataclass
from typing import Callable

from namo_bt.transport import protocol as P

log = logging.getLogger("namo-sim")

LEASE_BYTES = 8  # lease ids are 16 hex digits: public, they name a lease in commands
KEY_BYTES = 32


@dataclass
class Lease:
    """The robot's current holder: lease id, command key, liveliness token, name, robot clock
    at the grant [s], how many of its own commands were refused as stale (it watches this in
    ``diagnostics``: a robot that refuses its commands does not obey it), and since when its
    liveliness token is gone (the lease is kept through the grace)."""

    lease: str
    key: bytes
    token: str
    holder: str
    since: float
    stale: int = 0
    gone_since: float | None = None  # the grace's clock when the holder's token went (None: present)


class Authority:
    """Who may command the robot now.

    Args:
        token_alive: asks Zenoh whether the liveliness token ``authority/holder/<token>``
            is present now (the server's bounded liveliness query)
        on_change: called after every grant, take-over, renewal and lapse (the server stops the
            base, cancels a running goal and publishes ``diagnostics`` at once; a renewal only
            publishes); returns the seq of that ``diagnostics``
        grace: how long a lease outlives its holder's token [s on ``clock``] (0: it lapses at once)
        clock: the grace's clock [s]: the robot clock, or the wall clock where the robot clock
            stops with the link (lockstep)
        statuses: the latest action status of the robot's last few goals, told in every grant
            (read after ``on_change``, which may cancel a goal): a holder that re-claims after
            an outage missed the statuses published meanwhile
    """

    def __init__(self, token_alive: Callable[[str], bool], on_change: Callable[[str], int],
                 grace: float = 0.0, clock: Callable[[], float] = time.monotonic,
                 statuses: Callable[[], list[dict]] = list):
        self.token_alive = token_alive
        self.on_change = on_change
        self.statuses = statuses
        self.grace, self.clock = float(grace), clock
        self.sensing_key = secrets.token_bytes(KEY_BYTES)
        self.current: Lease | None = None
        self.counts = {"granted": 0, "refused": 0, "taken_over": 0, "lapsed": 0, "renewed": 0}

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
        self.expire()
        cur = self.current
        if cur is not None and cur.token == req["token"]:
            return self._renew(cur, published)
        if cur is not None:
            # the holder may have gone a moment ago without the robot having heard of it yet
            # (a bench worker's previous mission): ask Zenoh, never refuse on a stale belief;
            # but a holder cut off by an outage keeps the robot through the grace
            if cur.gone_since is not None or self.token_alive(cur.token):
                if not req["take_over"]:
                    self.counts["refused"] += 1
                    log.warning("claim by %s refused: held by %s since t=%.2f s%s",
                                req["holder"], cur.holder, cur.since,
                                " (its link is down: kept through the grace)" if cur.gone_since is not None else "")
                    extra = {} if cur.gone_since is None else \
                        {"grace_left": round(max(0.0, self.grace - (self.clock() - cur.gone_since)), 3)}
                    return P.error_reply(f"the robot is held by {cur.holder} since t={cur.since:.2f} s",
                                         holder=cur.holder, since=cur.since, **extra)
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
                                      stamp, previous, announce, dict(published or {}), self.statuses()))

    def _renew(self, cur: Lease, published: dict[str, int] | None) -> bytes:
        """The holder claims again with its own token (back after an outage): the same lease,
        and the statuses of the goals it may have missed (its goal ran on meanwhile)."""
        cur.gone_since = None
        self.counts["renewed"] += 1
        log.warning("lease %s renewed to %s (its token is back)", cur.lease, cur.holder)
        announce = self.on_change("renewed")
        return P.encode_grant(P.Grant(cur.lease, cur.key, self.sensing_key, cur.since, "", announce,
                                      dict(published or {}), self.statuses()))

    def release(self, payload: bytes, mac: bytes | None) -> bytes:
        """``authority/release`` (signed by the holder): the holder gives the robot up, and the
        lease lapses at once: a deliberate goodbye keeps no grace, so the next executive (a
        bench worker's next mission) is not refused."""
        cur = self.current
        if cur is None or not P.verify(cur.key, payload, mac):
            return P.error_reply("release refused: not signed by the holder")
        self._lapse(cur, "released by its holder")
        return P.encode_json({"ok": True})

    def token_gone(self, token: str) -> None:
        """A holder token vanished: the lease bound to it lapses, at once without a grace, else
        once the grace has passed without the token (:meth:`expire`)."""
        cur = self.current
        if cur is None or cur.token != token:
            return
        if self.grace <= 0:
            self._lapse(cur, "its liveliness token went")
        elif cur.gone_since is None:
            cur.gone_since = self.clock()
            log.warning("the liveliness token of %s (lease %s) went: the lease is kept for %.1f s "
                        "(link.grace) in case the link comes back", cur.holder, cur.lease, self.grace)

    def token_back(self, token: str) -> None:
        """A holder token appeared: the holder of a kept lease is reachable again."""
        cur = self.current
        if cur is not None and cur.token == token and cur.gone_since is not None:
            log.warning("the liveliness token of %s (lease %s) is back after %.2f s", cur.holder,
                        cur.lease, self.clock() - cur.gone_since)
            cur.gone_since = None

    def expire(self) -> None:
        """Let a kept lease lapse once its holder's token has been gone for the grace (called
        by the server's loop, and before every claim)."""
        cur = self.current
        if cur is not None and cur.gone_since is not None and self.clock() - cur.gone_since >= self.grace:
            self._lapse(cur, f"its liveliness token went {self.clock() - cur.gone_since:.1f} s ago "
                        f"(link.grace {self.grace:.1f} s)")

    def _lapse(self, cur: Lease, why: str) -> None:
        log.warning("lease %s of %s lapsed: %s", cur.lease, cur.holder, why)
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
