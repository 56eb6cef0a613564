"""The wire contract between the executive and the robot process (``namo-sim``).

Key expressions, message codecs and schema versions. Shared by both sides, documented in
``docs/protocol.md``. Standard library and numpy only: no zenoh import here (the Zenoh
configuration is built as a plain dict, turned into a ``zenoh.Config`` by the caller with
``zenoh.Config.from_json5(json.dumps(cfg))``).

Conventions: SI units, REP-103 frames (``map``: x east, y north, z up; ``base_link``: x forward,
y left), angles in radians CCW, ``stamp`` in seconds of the robot clock, ``seq`` a per-topic
counter increasing by one per message.

Every decoder raises :class:`DecodeError` for a malformed, non-finite, oversized or wrongly
versioned payload; a receiver drops such messages and counts them.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

#: Version of every payload schema in this module (JSON field ``schema``, scan header field).
SCHEMA_VERSION = 1
DEFAULT_ROBOT = "robot0"
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"

# Size limits (bytes): a payload above its limit is rejected before parsing.
MAX_COMMAND_BYTES = 1024  # cmd/vel, cancel, sim/step
MAX_GOAL_BYTES = 4096  # action goals, sim/reset
MAX_MESSAGE_BYTES = 1 << 20  # everything else (sensing, truth)
MAX_SCAN_RAYS = 16384

# ------------------------------------------------------------------ key expressions

POSE = "state/pose"
SCAN = "sensors/scan"
MARKERS = "sensors/markers"
IMAGE = "sensors/image"  # the camera's full frame, JPEG, only from ``namo-sim --images``
CMD_VEL = "cmd/vel"
SIM_STEP = "sim/step"
SIM_RESET = "sim/reset"
SIM_MISSION = "sim/mission"
SIM_CLOCK = "sim/clock"
TRUTH_POSE = "truth/pose"
TRUTH_MOS = "truth/mos"
TRUTH_COLLISIONS = "truth/collisions"
DIAGNOSTICS = "diagnostics"
ALIVE = "alive"
EXECUTIVE_ALIVE = "executive/alive"
AUTHORITY_CLAIM = "authority/claim"
AUTHORITY_RELEASE = "authority/release"  # the holder gives the robot up at once (no grace kept for it)
HOLDER_TOKEN = "authority/holder"  # liveliness: authority/holder/<token> of the claiming executive
BT_SNAPSHOT = "bt/snapshot"
MISSION_EVENTS = "mission/events"
ACTIONS = ("load", "unload")
ACTION_STATES = ("running", "succeeded", "failed", "canceled")


def prefix(robot: str = DEFAULT_ROBOT) -> str:
    """``namo/<robot>``; robot ids are plain names (letters, digits, ``_``, ``-``)."""
    if not robot or any(not (c.isalnum() or c in "_-") for c in robot):
        raise ValueError(f"bad robot id {robot!r}: use letters, digits, '_' or '-'")
    return f"namo/{robot}"


def key(name: str, robot: str = DEFAULT_ROBOT) -> str:
    """Full key expression, e.g. ``key(POSE) == "namo/robot0/state/pose"``."""
    return f"{prefix(robot)}/{name}"


def action_key(action: str, part: str, robot: str = DEFAULT_ROBOT) -> str:
    """``namo/<robot>/actions/<action>/<part>`` with part in goal, cancel, status."""
    if action not in ACTIONS:
        raise ValueError(f"unknown action {action!r}; known: {ACTIONS}")
    if part not in ("goal", "cancel", "status"):
        raise ValueError(f"unknown action part {part!r}")
    return f"{prefix(robot)}/actions/{action}/{part}"


# -------------------------------------------------------------------- zenoh config


_SOURCE_PATH = re.compile(r"\s+at\s+\S+\.rs:\d+\.?")


def zenoh_error(exc: BaseException) -> str:
    """A Zenoh error as a user reads it: without the Rust source path it ends in
    (``... at /root/.cargo/git/.../orchestrator.rs:447.``), which says nothing about the problem."""
    return _SOURCE_PATH.sub("", str(exc)).strip()


def zenoh_config(
    listen: Sequence[str] | str | None = ("tcp/127.0.0.1:0",),
    connect: Sequence[str] | str | None = None,
    mode: str = "peer",
    lease_ms: int | None = None,
) -> dict:
    """A Zenoh JSON5 configuration dict: listeners on loopback, multicast scouting off.

    ``listen`` / ``connect`` are endpoint strings (``tcp/127.0.0.1:7447``). Use as
    ``zenoh.Config.from_json5(json.dumps(zenoh_config(...)))``.
    """
    if isinstance(listen, str):
        listen = [listen]
    if isinstance(connect, str):
        connect = [connect]
    if mode not in ("peer", "client", "router"):
        raise ValueError(f"bad zenoh mode {mode!r}")
    cfg: dict[str, Any] = {
        "mode": mode,
        "scouting": {"multicast": {"enabled": False}},
        # no shared memory: nothing here publishes into it, and each session Zenoh 1.10 opened
        # with it left a /dev/shm segment mapped and open after its close (namo-bench soak:
        # one descriptor and about 2.5 MB of RSS a mission in the executive)
        "transport": {"shared_memory": {"enabled": False}},
    }
    if mode != "client":
        cfg["listen"] = {"endpoints": list(listen or [])}
    if connect:
        # a lost router or peer is tried again every 0.25 s, then every 0.5 s: Zenoh's own 1 s
        # doubling to 4 s made a 2 s outage last 3-4 s, beyond link.grace (a TCP connect a
        # second or two on loopback or a LAN costs nothing)
        cfg["connect"] = {"endpoints": list(connect),
                          "retry": {"period_init_ms": 250, "period_max_ms": 500, "period_increase_factor": 2.0}}
    if lease_ms is not None:
        cfg["transport"]["link"] = {"tx": {"lease": int(lease_ms)}}
    return cfg


WHOLE_BLOCKS = ("connect/retry",)  # zenoh_config blocks inserted whole over a file, not leaf by leaf


def zenoh_session_config(base: Mapping[str, Any], file: str | Path | None = None):
    """A ``zenoh.Config``: ``file`` (JSON5: TLS, credentials, access control; see
    ``configs/zenoh/``) with every leaf of ``base`` (:func:`zenoh_config`) set over it.

    In the file, ``${CERTS}`` is replaced by ``$NAMO_CERTS`` (default ``certs``, absolute) and
    ``${CERTS_FILE:name}`` by the stripped contents of that file there (a password). A file
    that cannot be read or parsed raises ``ValueError`` naming it.
    """
    import zenoh  # only the processes need it; the codecs above do not

    if file is None:
        return zenoh.Config.from_json5(json.dumps(base))
    path = Path(file)
    certs = Path(os.environ.get("NAMO_CERTS", "certs")).resolve()
    try:
        text = path.read_text(encoding="utf-8")
        text = re.sub(r"\$\{CERTS_FILE:([^}]+)\}",
                      lambda m: json.dumps((certs / m.group(1)).read_text(encoding="utf-8").strip())[1:-1],
                      text)
        cfg = zenoh.Config.from_json5(text.replace("${CERTS}", str(certs)))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the Zenoh configuration: {exc}") from None
    except zenoh.ZError as exc:  # JSON5 syntax, an unknown key or a value of the wrong type
        raise ValueError(f"{path}: bad Zenoh configuration: {exc}") from None

    def leaves(prefix: str, value: Any):
        # connect/retry is an optional block to Zenoh: set whole (its leaves are "unknown keys"
        # until it exists)
        if isinstance(value, Mapping) and prefix not in WHOLE_BLOCKS:
            for k, v in value.items():
                yield from leaves(f"{prefix}/{k}" if prefix else str(k), v)
        else:
            yield prefix, value

    for key, value in leaves("", base):
        cfg.insert_json5(key, json.dumps(value))
    return cfg


# ------------------------------------------------------------------------- errors


class DecodeError(ValueError):
    """A payload that must be dropped: malformed, non-finite, oversized or wrong version."""

    def __init__(self, reason: str, kind: str = "malformed"):
        self.reason = reason
        self.kind = kind  # malformed | nonfinite | oversized | version
        super().__init__(reason)


def _bytes(payload: Any) -> bytes:
    if isinstance(payload, (bytes, bytearray, memoryview)):
        return bytes(payload)
    if isinstance(payload, str):
        return payload.encode("utf-8")
    to_bytes = getattr(payload, "to_bytes", None)  # zenoh.ZBytes
    if to_bytes is not None:
        return bytes(to_bytes())
    raise DecodeError(f"payload of type {type(payload).__name__} is not bytes")


def _finite(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DecodeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise DecodeError(f"{name} must be finite, got {value!r}", "nonfinite")
    return v


def _int(value: Any, name: str, lo: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise DecodeError(f"{name} must be an integer, got {value!r}")
    if value < lo or value >= 1 << 63:
        raise DecodeError(f"{name} out of range, got {value!r}")
    return int(value)


def _str(value: Any, name: str, max_len: int = 256) -> str:
    if not isinstance(value, str):
        raise DecodeError(f"{name} must be a string, got {value!r}")
    if len(value) > max_len:
        raise DecodeError(f"{name} longer than {max_len}", "oversized")
    return value


def _reject_constant(token: str) -> float:
    raise DecodeError(f"non-finite number {token} in JSON", "nonfinite")


def decode_json(payload: Any, max_bytes: int = MAX_MESSAGE_BYTES) -> dict:
    """Parse a JSON object payload; rejects oversized, non-object, NaN/Infinity and bad version."""
    data = _bytes(payload)
    if len(data) > max_bytes:
        raise DecodeError(f"payload of {len(data)} bytes exceeds {max_bytes}", "oversized")
    try:
        obj = json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except DecodeError:
        raise
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise DecodeError(f"not JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise DecodeError("payload must be a JSON object")
    if "schema" in obj and obj["schema"] != SCHEMA_VERSION:
        raise DecodeError(f"schema {obj['schema']!r} != {SCHEMA_VERSION}", "version")
    return obj


def encode_json(obj: Mapping[str, Any]) -> bytes:
    """Serialise with ``schema`` added; refuses NaN/Infinity (``allow_nan=False``)."""
    out = {"schema": SCHEMA_VERSION}
    out.update(obj)
    return json.dumps(out, allow_nan=False, separators=(",", ":")).encode("utf-8")


def _matrix(value: Any, n: int, name: str) -> list[list[float]]:
    if not isinstance(value, list) or len(value) != n:
        raise DecodeError(f"{name} must be a {n}x{n} list")
    rows = []
    for i, row in enumerate(value):
        if not isinstance(row, list) or len(row) != n:
            raise DecodeError(f"{name} must be a {n}x{n} list")
        rows.append([_finite(v, f"{name}[{i}]") for v in row])
    return rows


def _need(obj: Mapping[str, Any], *names: str) -> None:
    for n in names:
        if n not in obj:
            raise DecodeError(f"missing field {n!r}")


# -------------------------------------------------------------------------- pose


@dataclass(frozen=True)
class Pose:
    """``state/pose``: localisation estimate in ``map`` (cov over x [m], y [m], theta [rad])."""

    stamp: float
    seq: int
    x: float
    y: float
    theta: float
    cov: list = field(default_factory=lambda: [[0.0] * 3 for _ in range(3)])


def encode_pose(p: Pose) -> bytes:
    return encode_json(
        {"stamp": p.stamp, "seq": p.seq, "x": p.x, "y": p.y, "theta": p.theta, "cov": p.cov}
    )


def decode_pose(payload: Any) -> Pose:
    o = decode_json(payload)
    _need(o, "stamp", "seq", "x", "y", "theta", "cov")
    return Pose(
        _finite(o["stamp"], "stamp"),
        _int(o["seq"], "seq"),
        _finite(o["x"], "x"),
        _finite(o["y"], "y"),
        _finite(o["theta"], "theta"),
        _matrix(o["cov"], 3, "cov"),
    )


# -------------------------------------------------------------------------- scan

SCAN_MAGIC = b"NSCN"
#: little-endian: magic 4s, version u16, reserved u16, stamp f64, seq u32, angle_min f32,
#: angle_increment f32, range_min f32, range_max f32, count u32  -> 40 bytes
SCAN_HEADER = struct.Struct("<4sHHdIffffI")
assert SCAN_HEADER.size == 40


@dataclass(frozen=True)
class Scan:
    """``sensors/scan``: ranges [m] from the base_link origin; ray i at angle_min + i*angle_increment.

    A ray with no return within range_max is ``+inf`` (REP-117)."""

    stamp: float
    seq: int
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray

    def angles(self) -> np.ndarray:
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))


def encode_scan(s: Scan) -> bytes:
    r = np.asarray(s.ranges, dtype="<f4")
    head = SCAN_HEADER.pack(
        SCAN_MAGIC, SCHEMA_VERSION, 0, float(s.stamp), int(s.seq) & 0xFFFFFFFF,
        s.angle_min, s.angle_increment, s.range_min, s.range_max, len(r),
    )
    return head + r.tobytes()


def decode_scan(payload: Any) -> Scan:
    data = _bytes(payload)
    if len(data) > SCAN_HEADER.size + 4 * MAX_SCAN_RAYS:
        raise DecodeError(f"scan of {len(data)} bytes too large", "oversized")
    if len(data) < SCAN_HEADER.size:
        raise DecodeError("scan shorter than its header")
    magic, ver, _res, stamp, seq, amin, ainc, rmin, rmax, count = SCAN_HEADER.unpack_from(data)
    if magic != SCAN_MAGIC:
        raise DecodeError(f"bad scan magic {magic!r}")
    if ver != SCHEMA_VERSION:
        raise DecodeError(f"scan schema {ver} != {SCHEMA_VERSION}", "version")
    if len(data) != SCAN_HEADER.size + 4 * count:
        raise DecodeError(f"scan count {count} does not match {len(data)} bytes")
    for name, v in (("stamp", stamp), ("angle_min", amin), ("angle_increment", ainc),
                    ("range_min", rmin), ("range_max", rmax)):
        if not math.isfinite(v):
            raise DecodeError(f"scan {name} not finite", "nonfinite")
    ranges = np.frombuffer(data, dtype="<f4", offset=SCAN_HEADER.size, count=count).astype(float)
    if np.isnan(ranges).any() or (ranges < 0).any():
        raise DecodeError("scan has NaN or negative ranges", "nonfinite")
    return Scan(stamp, seq, amin, ainc, rmin, rmax, ranges)


# ----------------------------------------------------------------------- markers


@dataclass(frozen=True)
class Detection:
    """One MO seen by the camera: its centre's range [m] and bearing [rad] in base_link.

    ``cov`` is 2x2 over (range, bearing)."""

    id: int
    range: float
    bearing: float
    cov: list


@dataclass(frozen=True)
class Markers:
    stamp: float
    seq: int
    detections: list


def encode_markers(m: Markers) -> bytes:
    return encode_json({
        "stamp": m.stamp, "seq": m.seq,
        "detections": [
            {"id": d.id, "range": d.range, "bearing": d.bearing, "cov": d.cov} for d in m.detections
        ],
    })


def decode_markers(payload: Any) -> Markers:
    o = decode_json(payload)
    _need(o, "stamp", "seq", "detections")
    dets = o["detections"]
    if not isinstance(dets, list) or len(dets) > 1000:
        raise DecodeError("detections must be a list (<= 1000)")
    out = []
    for i, d in enumerate(dets):
        if not isinstance(d, dict):
            raise DecodeError(f"detections[{i}] must be an object")
        _need(d, "id", "range", "bearing", "cov")
        rng = _finite(d["range"], "range")
        if rng < 0:
            raise DecodeError("range must be >= 0")
        out.append(Detection(_int(d["id"], "id"), rng, _finite(d["bearing"], "bearing"),
                             _matrix(d["cov"], 2, "cov")))
    return Markers(_finite(o["stamp"], "stamp"), _int(o["seq"], "seq"), out)


# ------------------------------------------------------------------------- image

IMAGE_MAGIC = b"NIMG"
#: little-endian: magic 4s, version u16, reserved u16, stamp f64, seq u32, width u16,
#: height u16, format 4s (``jpeg``), size u32 (the bytes of the image after the header) -> 32 bytes
IMAGE_HEADER = struct.Struct("<4sHHdIHH4sI")
assert IMAGE_HEADER.size == 32
IMAGE_FORMATS = ("jpeg",)
MAX_IMAGE_SIDE = 4096  # [px], as robot.yaml's camera allows
_JPEG_SOI, _JPEG_EOI = b"\xff\xd8", b"\xff\xd9"


@dataclass(frozen=True)
class Image:
    """``sensors/image``: one full camera frame, compressed (``format`` ``jpeg``), of
    ``width`` x ``height`` pixels, taken at ``stamp`` [s] by the forward camera (the detector's
    own: same intrinsics and pose); ``data`` the compressed bytes."""

    stamp: float
    seq: int
    width: int
    height: int
    format: str
    data: bytes


def encode_image(m: Image) -> bytes:
    if m.format not in IMAGE_FORMATS:
        raise ValueError(f"bad image format {m.format!r}; known: {IMAGE_FORMATS}")
    head = IMAGE_HEADER.pack(IMAGE_MAGIC, SCHEMA_VERSION, 0, float(m.stamp), int(m.seq) & 0xFFFFFFFF,
                             int(m.width), int(m.height), m.format.encode("ascii"), len(m.data))
    return head + bytes(m.data)


def decode_image(payload: Any) -> Image:
    """Checks the header, the sizes and that the bytes are framed as a JPEG (start and end
    markers); the image itself is not decoded here (the executive only records it)."""
    data = _bytes(payload)
    if len(data) > MAX_MESSAGE_BYTES:
        raise DecodeError(f"image of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}", "oversized")
    if len(data) < IMAGE_HEADER.size:
        raise DecodeError("image shorter than its header")
    magic, ver, _res, stamp, seq, w, h, fmt, size = IMAGE_HEADER.unpack_from(data)
    if magic != IMAGE_MAGIC:
        raise DecodeError(f"bad image magic {magic!r}")
    if ver != SCHEMA_VERSION:
        raise DecodeError(f"image schema {ver} != {SCHEMA_VERSION}", "version")
    if not math.isfinite(stamp):
        raise DecodeError("image stamp not finite", "nonfinite")
    if not (0 < w <= MAX_IMAGE_SIDE and 0 < h <= MAX_IMAGE_SIDE):
        raise DecodeError(f"image of {w}x{h} px")
    name = fmt.rstrip(b"\0").decode("ascii", "replace")
    if name not in IMAGE_FORMATS:
        raise DecodeError(f"image format {name!r} unknown; known: {IMAGE_FORMATS}")
    body = data[IMAGE_HEADER.size:]
    if len(body) != size:
        raise DecodeError(f"image size {size} does not match {len(body)} bytes")
    if jpeg_size(body) != (w, h):
        raise DecodeError(f"image header says {w}x{h} px, its JPEG {jpeg_size(body)}")
    return Image(stamp, seq, w, h, name, body)


_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}  # start-of-frame markers (not DHT, JPG, DAC)


def jpeg_size(data: bytes) -> tuple[int, int]:
    """(width, height) [px] of JPEG bytes, read from its frame header (the image is not
    decoded); :class:`DecodeError` when the bytes are not a JPEG (start, end or frame marker
    missing)."""
    if not (data.startswith(_JPEG_SOI) and data.endswith(_JPEG_EOI)):
        raise DecodeError("image bytes are not a JPEG (no start or end marker)")
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            raise DecodeError(f"JPEG marker expected at byte {i}")
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if 0xD0 <= marker <= 0xD7 or marker == 0x01:  # no length
            i += 2
            continue
        length = int.from_bytes(data[i + 2:i + 4], "big")
        if marker in _SOF:
            if length < 7 or i + 9 > len(data):
                raise DecodeError("JPEG frame header truncated")
            h, w = int.from_bytes(data[i + 5:i + 7], "big"), int.from_bytes(data[i + 7:i + 9], "big")
            return w, h
        if marker == 0xDA or length < 2:  # scan data before any frame header
            break
        i += 2 + length
    raise DecodeError("JPEG without a frame header")


# ----------------------------------------------------------------------- cmd/vel


@dataclass(frozen=True)
class CmdVel:
    """``cmd/vel``: linear v [m/s] along base_link x, angular w [rad/s] CCW; ``lease``: the
    lease of the executive that sends it (``authority/claim``), None for none."""

    seq: int
    v: float
    w: float
    lease: str | None = None


def encode_cmd_vel(c: CmdVel) -> bytes:
    d: dict[str, Any] = {"seq": c.seq, "v": c.v, "w": c.w}
    if c.lease is not None:
        d["lease"] = c.lease
    return encode_json(d)


def decode_cmd_vel(payload: Any) -> CmdVel:
    o = decode_json(payload, MAX_COMMAND_BYTES)
    _need(o, "seq", "v", "w")
    lease = o.get("lease")
    return CmdVel(_int(o["seq"], "seq"), _finite(o["v"], "v"), _finite(o["w"], "w"),
                  None if lease is None else _str(lease, "lease", LEASE_ID_MAX))


# --------------------------------------------------------------------- authority
#
# One executive commands the robot at a time. It declares the liveliness token
# ``authority/holder/<token>`` and claims the robot on ``authority/claim``; the reply (seen by
# the claimant only: Zenoh routes a reply to its querier) names the lease and two secrets. Its
# commands (cmd/vel, action goals and cancels, sim/step and sim/reset while it holds the robot)
# carry ``lease`` in the payload and, as the Zenoh attachment, HMAC-SHA256(command_key,
# payload). Everything the robot publishes carries HMAC-SHA256(sensing_key, payload) as its
# attachment: the executive believes only what verifies. A stranger can read every payload but
# can forge neither.

LEASE_ID_MAX = 64
MAC_BYTES = 32  # HMAC-SHA256 digest


def sign(key: bytes, payload: bytes) -> bytes:
    """The attachment of ``payload``: HMAC-SHA256 under ``key`` (32 bytes)."""
    return hmac.new(key, payload, hashlib.sha256).digest()


def verify(key: bytes | None, payload: bytes, mac: bytes | None) -> bool:
    """True when ``mac`` is ``payload``'s HMAC-SHA256 under ``key`` (constant-time compare)."""
    if key is None or mac is None or len(mac) != MAC_BYTES:
        return False
    return hmac.compare_digest(sign(key, payload), mac)


def lease_of(payload: bytes) -> str | None:
    """The ``lease`` a command names, without validating the rest (None: none, or unreadable):
    tells a command for no lease from one for somebody else's."""
    if len(payload) > MAX_GOAL_BYTES:
        return None
    try:
        obj = json.loads(payload.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return None
    lease = obj.get("lease") if isinstance(obj, dict) else None
    return lease if isinstance(lease, str) else None


def encode_claim(holder: str, token: str, take_over: bool = False) -> bytes:
    """``authority/claim`` request: who claims (a name for people), its liveliness token's last
    chunk, and whether to take the robot from a current holder."""
    return encode_json({"holder": holder, "token": token, "take_over": bool(take_over)})


def decode_claim(payload: Any) -> dict:
    o = decode_json(payload, MAX_GOAL_BYTES)
    _need(o, "holder", "token")
    token = _str(o["token"], "token", LEASE_ID_MAX)
    if not token or any(not (c.isalnum() or c in "_-") for c in token):
        raise DecodeError(f"token must be letters, digits, '_' or '-', got {token!r}")
    take_over = o.get("take_over", False)
    if not isinstance(take_over, bool):
        raise DecodeError("take_over must be a boolean")
    return {"holder": _str(o["holder"], "holder", 256), "token": token, "take_over": take_over}


@dataclass(frozen=True)
class Grant:
    """A granted claim: the lease id, the secret that signs its commands, the secret that signs
    everything the robot publishes, the robot clock at the grant [s], who held it before (a
    take-over; "" otherwise), the seq of the ``diagnostics`` that announced the grant (the
    ones before it say nothing about this lease), per sensing key the seq its next message
    will have (what the claimant never receives from there on was lost), and the latest
    action status of the robot's last few goals, as published on ``actions/<name>/status``
    (a holder back from an outage learns at once how the goal it missed ended; each item is
    decoded, and a malformed one dropped and counted, by the claimant)."""

    lease: str
    command_key: bytes
    sensing_key: bytes
    stamp: float
    previous: str = ""
    announce_seq: int = 0
    published: dict = field(default_factory=dict)
    statuses: list = field(default_factory=list)


def encode_grant(g: Grant) -> bytes:
    return encode_json({"ok": True, "lease": g.lease, "command_key": g.command_key.hex(),
                        "sensing_key": g.sensing_key.hex(), "stamp": g.stamp, "previous": g.previous,
                        "announce_seq": g.announce_seq, "published": dict(g.published),
                        "statuses": list(g.statuses)})


def decode_published(value: Any) -> dict[str, int]:
    """``{key: next seq}`` of the sensing keys (grant and ``diagnostics``); others ignored."""
    if not isinstance(value, dict):
        return {}
    return {k: _int(v, k) for k, v in value.items() if k in (POSE, SCAN, MARKERS)}


def decode_grant(obj: Mapping[str, Any]) -> Grant:
    """The claim reply (already parsed, ``ok`` true) as a :class:`Grant`."""
    _need(obj, "lease", "command_key", "sensing_key", "stamp")
    try:
        ck = bytes.fromhex(_str(obj["command_key"], "command_key", 128))
        sk = bytes.fromhex(_str(obj["sensing_key"], "sensing_key", 128))
    except ValueError:
        raise DecodeError("keys must be hex") from None
    if len(ck) < 16 or len(sk) < 16:
        raise DecodeError("keys shorter than 16 bytes")
    return Grant(_str(obj["lease"], "lease", LEASE_ID_MAX), ck, sk, _finite(obj["stamp"], "stamp"),
                 str(obj.get("previous", "")), _int(obj.get("announce_seq", 0), "announce_seq"),
                 decode_published(obj.get("published")),
                 list(obj["statuses"]) if isinstance(obj.get("statuses"), list) else [])


# ----------------------------------------------------------------------- actions


def encode_load_goal(marker_id: int, lease: str | None = None) -> bytes:
    d: dict[str, Any] = {"marker_id": int(marker_id)}
    if lease is not None:
        d["lease"] = lease
    return encode_json(d)


def encode_unload_goal(x: float, y: float, theta: float | None = None, lease: str | None = None) -> bytes:
    d: dict[str, Any] = {"x": x, "y": y}
    if theta is not None:
        d["theta"] = theta
    if lease is not None:
        d["lease"] = lease
    return encode_json(d)


def decode_goal(action: str, payload: Any) -> dict:
    """Validate a goal: load ``{marker_id}`` or unload ``{x, y[, theta]}`` (map frame)."""
    o = decode_json(payload, MAX_GOAL_BYTES)
    if action == "load":
        _need(o, "marker_id")
        return {"marker_id": _int(o["marker_id"], "marker_id")}
    if action == "unload":
        _need(o, "x", "y")
        g = {"x": _finite(o["x"], "x"), "y": _finite(o["y"], "y")}
        if o.get("theta") is not None:
            g["theta"] = _finite(o["theta"], "theta")
        return g
    raise DecodeError(f"unknown action {action!r}")


def encode_goal_reply(accepted: bool, goal_id: str | None, reason: str = "") -> bytes:
    return encode_json({"accepted": bool(accepted), "goal_id": goal_id, "reason": reason})


def decode_goal_reply(payload: Any) -> dict:
    o = decode_json(payload)
    _need(o, "accepted", "goal_id", "reason")
    if not isinstance(o["accepted"], bool):
        raise DecodeError("accepted must be a boolean")
    return {"accepted": o["accepted"], "goal_id": o["goal_id"], "reason": str(o["reason"])}


def decode_cancel(payload: Any) -> dict:
    """Cancel request ``{goal_id}`` (optional: empty payload cancels the running goal)."""
    data = _bytes(payload) if payload is not None else b""
    if not data.strip():
        return {"goal_id": None}
    o = decode_json(data, MAX_COMMAND_BYTES)
    gid = o.get("goal_id")
    return {"goal_id": None if gid is None else _str(gid, "goal_id")}


def encode_status(goal_id: str, state: str, reason: str, stamp: float) -> bytes:
    if state not in ACTION_STATES:
        raise ValueError(f"bad action state {state!r}")
    return encode_json({"goal_id": goal_id, "state": state, "reason": reason, "stamp": stamp})


def decode_status(payload: Any) -> dict:
    o = decode_json(payload)
    _need(o, "goal_id", "state", "reason", "stamp")
    if o["state"] not in ACTION_STATES:
        raise DecodeError(f"bad state {o['state']!r}")
    return {"goal_id": _str(o["goal_id"], "goal_id"), "state": o["state"],
            "reason": str(o["reason"]), "stamp": _finite(o["stamp"], "stamp")}


# ---------------------------------------------------------------------- sim/step

MAX_STEP_DT = 60.0


def encode_step(dt: float, cmd_seq: int | None = None) -> bytes:
    """``sim/step`` request. ``cmd_seq``: the seq of the last ``cmd/vel`` sent before this step;
    the robot process then applies that command before stepping (Zenoh may deliver a put after
    a later query: without ``cmd_seq`` a lockstep run is repeatable only if it never races)."""
    d: dict[str, Any] = {"dt": dt}
    if cmd_seq is not None:
        d["cmd_seq"] = int(cmd_seq)
    return encode_json(d)


def decode_step_request(payload: Any) -> tuple[float, int | None]:
    """``sim/step`` request ``{dt[, cmd_seq]}``: seconds to advance, 0 <= dt <= 60."""
    o = decode_json(payload, MAX_COMMAND_BYTES)
    _need(o, "dt")
    dt = _finite(o["dt"], "dt")
    if dt < 0 or dt > MAX_STEP_DT:
        raise DecodeError(f"dt must be in [0, {MAX_STEP_DT}], got {dt}")
    cmd_seq = o.get("cmd_seq")
    return dt, (None if cmd_seq is None else _int(cmd_seq, "cmd_seq"))


def decode_step(payload: Any) -> float:
    """The ``dt`` of a ``sim/step`` request."""
    return decode_step_request(payload)[0]


def encode_reset(scenario: str, seed: int) -> bytes:
    return encode_json({"scenario": scenario, "seed": int(seed)})


def decode_reset(payload: Any) -> dict:
    """``sim/reset`` request ``{scenario, seed}`` (scenario name or file path)."""
    o = decode_json(payload, MAX_GOAL_BYTES)
    _need(o, "scenario", "seed")
    return {"scenario": _str(o["scenario"], "scenario", 1024), "seed": _int(o["seed"], "seed")}


def error_reply(reason: str, **extra: Any) -> bytes:
    """Reply payload of a failed query: ``{ok: false, error}``."""
    d = {"ok": False, "error": reason}
    d.update(extra)
    return encode_json(d)


def encode_iterable_floats(values: Iterable[float]) -> list[float]:
    """Plain float list (helper for JSON encoding of numpy arrays)."""
    return [float(v) for v in values]


def encode_publication(name: str, msg: Any) -> bytes:
    """The namo wire's payload of one of the robot's publications: ``name`` relative to
    ``namo/<robot>``, ``msg`` as :class:`sim.engine.Simulator` emits it (a :class:`Pose`,
    :class:`Scan`, :class:`Markers` or :class:`Image`; a status dict on ``actions/<name>/status``; a dict to go
    as JSON on every other key)."""
    if name == POSE:
        return encode_pose(msg)
    if name == SCAN:
        return encode_scan(msg)
    if name == MARKERS:
        return encode_markers(msg)
    if name == IMAGE:
        return encode_image(msg)
    if name.startswith("actions/") and name.endswith("/status"):
        return encode_status(msg["goal_id"], msg["state"], msg["reason"], msg["stamp"])
    return encode_json(msg)
