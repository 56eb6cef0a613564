"""``tree.btlog``: the mission's tree and its status changes in BehaviorTree.CPP's FileLogger2
format, which Groot2 replays.

The layout is that of BT.CPP 4.10's ``bt_file_logger_v2.cpp``: ``b"BTCPP4-FileLogger2"``,
``uint8 1``, ``int32 LE`` length of the XML, the XML with a ``_uid`` on each node
(:attr:`namo_bt.observe.groot2.UidTree.xml`), ``int64 LE`` first timestamp [µs], then one 9-byte
transition per status change of a node (:func:`namo_bt.observe.groot2.pack_transition`). Timestamps
are on the robot clock, not the epoch: a lockstep mission's file is the same every run.
"""

from __future__ import annotations

import struct
from pathlib import Path

from namo_bt.observe.groot2 import pack_transition

MAGIC = b"BTCPP4-FileLogger2"
VERSION = 1


class BtLogWriter:
    """Writes ``tree.btlog``; a :class:`namo_bt.observe.groot2.StatusTrack` sink and a context manager.

    The header is written with the first transitions (their stamp is the first timestamp), or
    at :meth:`close` with a first timestamp of 0 when the tree never ran.

    Args:
        path: the file (BT.CPP insists on the ``.btlog`` suffix, and so does Groot2)
        xml: the tree's XML with ``_uid`` attributes
    """

    def __init__(self, path: Path, xml: str):
        if Path(path).suffix != ".btlog":
            raise ValueError(f"{path}: the file extension must be .btlog")
        self.path = Path(path)
        self.xml = xml.encode()
        self.file = open(path, "wb")
        self.first: float | None = None  # [s, robot clock]
        self.count = 0

    def _header(self, first: float) -> None:
        self.first = first
        self.file.write(MAGIC + bytes([VERSION]) + struct.pack("<i", len(self.xml)) + self.xml
                        + struct.pack("<q", round(first * 1e6)))

    def __call__(self, stamp: float, changes: list[tuple[int, int]]) -> None:
        """Append the transitions ``(uid, status)`` of robot time ``stamp`` [s]."""
        if self.first is None:
            self._header(stamp)
        assert self.first is not None
        self.file.write(b"".join(pack_transition(stamp - self.first, uid, status)
                                 for uid, status in changes))
        self.count += len(changes)

    def close(self) -> None:
        """Finish the file (a header even if nothing ran) and close it."""
        if self.file.closed:
            return
        if self.first is None:
            self._header(0.0)
        self.file.close()

    def __enter__(self) -> BtLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
