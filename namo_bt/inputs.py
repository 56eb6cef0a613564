"""Bad input and the bounded readers of every input file.

:class:`ConfigError` is the one error of a bad configuration, world, scenario or tree file: it
names the file, the field and the value, and the commands turn it into exit code 2.

Every file the executive or the robot process is given is read here, and only here, within
stated bounds, so that a hostile or mistaken file ends in a ConfigError within a second and in
bounded memory instead of a traceback, an endless read or gigabytes of memory:

- :func:`read_bounded`: regular files only (not a directory, a FIFO, ``/dev/zero``), at most
  ``limit`` bytes, never more read than that;
- :func:`load_yaml`: a YAML file of at most :data:`MAX_YAML_BYTES`, its nesting at most
  :data:`MAX_YAML_DEPTH` deep, at most :data:`MAX_YAML_ALIASES` aliases and at most
  :data:`MAX_YAML_NODES` nodes once every alias is expanded (a "billion laughs" file is a few
  hundred bytes that expand to 10^9 nodes; a consumer that walks or prints it never ends);
- :func:`read_xml`: an XML file of at most :data:`MAX_XML_BYTES`, without a DTD (no entities),
  at most :data:`MAX_XML_DEPTH` elements deep and :data:`MAX_XML_ELEMENTS` elements in all,
  checked while it streams in, before a tree of it is built.

Only the standard library and PyYAML: the robot process reads its files through here too.
"""

from __future__ import annotations

import os
import reprlib
import stat
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import yaml

MAX_YAML_BYTES = 1_000_000
MAX_XML_BYTES = 5_000_000
#: nesting of YAML collections; the shipped files nest 4 deep
MAX_YAML_DEPTH = 32
#: aliases (``*name``) in one YAML file; the shipped files use none
MAX_YAML_ALIASES = 100
#: nodes of a YAML file with every alias expanded; an alias-free file under MAX_YAML_BYTES has
#: fewer (a node takes at least two bytes)
MAX_YAML_NODES = 1_000_000
#: element nesting of a tree file; the shipped trees are 12 deep
MAX_XML_DEPTH = 64
#: elements of a tree file; the shipped trees have about 70
MAX_XML_ELEMENTS = 10_000

_READ_CHUNK = 1 << 16

# values in messages are shown shortened: a message is one line, whatever the file held
_SHORT = reprlib.Repr()
_SHORT.maxstring = 120
_SHORT.maxother = 120
_SHORT.maxlist = _SHORT.maxtuple = _SHORT.maxdict = _SHORT.maxset = 8
_SHORT.maxlevel = 3


def short_repr(value: Any) -> str:
    """``repr(value)`` cut to a bounded length, in bounded time (also for shared, nested data)."""
    return _SHORT.repr(value)


class ConfigError(ValueError):
    """A configuration, scenario or tree file is invalid.

    Args:
        file: the file that was read
        field: dotted path of the offending field (``"" `` for the whole file)
        value: the value found there
        problem: what is wrong, in words
    """

    def __init__(self, file: str | Path, field: str, value: Any, problem: str):
        self.file = str(file)
        self.field = field
        self.value = value
        self.problem = " ".join(str(problem).split())  # one line (a parser's message may have several)
        where = f"{self.file}: {field}" if field else self.file
        super().__init__(f"{where}: {self.problem} (got {short_repr(value)})")

    def __reduce__(self):
        """Pickled with its fields, not by calling ``__init__`` with ``args`` (which holds only the
        message): an experiment worker's error must reach its driver, and multiprocessing's result
        thread dies on an exception it cannot rebuild, leaving the pool waiting for good."""
        return _rebuilt, (type(self), self.args, dict(self.__dict__))


def _rebuilt(cls: type[BaseException], args: tuple, state: dict) -> BaseException:
    """An exception of ``cls`` with ``args`` and the attributes ``state``, without its ``__init__``."""
    e = cls.__new__(cls)
    e.args = args
    e.__dict__.update(state)
    return e


def _kind_of(mode: int) -> str:
    """What a non-regular file is, in words."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def read_bounded(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    The file is looked at before it is opened (a FIFO would block an open, a device read without
    end), opened without blocking and looked at again (it may have been swapped), and read no
    further than ``limit + 1`` bytes (it may grow while it is read).

    Raises:
        ConfigError: it does not exist, cannot be read, is not a regular file or is larger
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise ConfigError(path, "", str(path), f"cannot read {what}: {exc.strerror}") from None
    if not stat.S_ISREG(mode):
        raise ConfigError(path, "", str(path), f"{what} is {_kind_of(mode)}, not a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError(path, "", str(path), f"cannot read {what}: {exc.strerror}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(path, "", str(path), f"{what} is {_kind_of(info.st_mode)}, not a regular file")
        if info.st_size > limit:
            raise ConfigError(path, "", info.st_size, f"{what} larger than its limit of {limit} bytes")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(_READ_CHUNK, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ConfigError(path, "", str(path), f"cannot read {what}: {exc.strerror}") from None
    finally:
        os.close(fd)
    if size > limit:
        raise ConfigError(path, "", size, f"{what} larger than its limit of {limit} bytes (it grew)")
    return b"".join(chunks)


# ------------------------------------------------------------------------------- YAML


def _where(mark: Any) -> str:
    return f"line {mark.line + 1}" if mark is not None else ""


def check_yaml_events(events, path: str | Path) -> int:
    """The node count of a YAML event stream with every alias expanded. Refuses one nested
    deeper than :data:`MAX_YAML_DEPTH`, with more than :data:`MAX_YAML_ALIASES` aliases, or with
    more than :data:`MAX_YAML_NODES` nodes once every alias is expanded (a recursive alias
    expands without end).

    The expanded size is counted as the events go by: each scalar and collection is one node,
    an alias as many as its anchor's node held when it was complete. So the check takes time
    and memory in the size of the file, never in that of its expansion."""
    anchor_sizes: dict[str, int] = {}
    open_nodes: list[tuple[str | None, int]] = []  # (anchor, expanded count at its start)
    expanded = aliases = 0
    for event in events:
        if isinstance(event, yaml.AliasEvent):
            aliases += 1
            if aliases > MAX_YAML_ALIASES:
                raise ConfigError(path, _where(event.start_mark), aliases,
                                  f"more than {MAX_YAML_ALIASES} YAML aliases")
            if any(anchor == event.anchor for anchor, _ in open_nodes):
                raise ConfigError(path, _where(event.start_mark), f"*{event.anchor}",
                                  "a YAML alias inside its own anchor (it expands without end)")
            expanded += anchor_sizes.get(event.anchor, 0)  # an unknown alias: the loader says so
        elif isinstance(event, yaml.ScalarEvent):
            expanded += 1
            if event.anchor is not None:
                anchor_sizes[event.anchor] = 1
        elif isinstance(event, yaml.CollectionStartEvent):
            expanded += 1
            open_nodes.append((event.anchor, expanded - 1))
            if len(open_nodes) > MAX_YAML_DEPTH:
                raise ConfigError(path, _where(event.start_mark), len(open_nodes),
                                  f"YAML nested deeper than {MAX_YAML_DEPTH} levels")
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, start = open_nodes.pop()
            if anchor is not None:
                anchor_sizes[anchor] = expanded - start
        if expanded > MAX_YAML_NODES:
            mark = getattr(event, "start_mark", None)
            raise ConfigError(path, _where(mark), expanded,
                              f"more than {MAX_YAML_NODES} YAML nodes with the aliases expanded")
    return expanded


_Loader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when installed: 10x faster


def load_yaml(path: str | Path, what: str = "YAML file") -> Any:
    """Read and parse a YAML file within the bounds of this module (safe loader: plain data only).

    The file is parsed twice: once into events, checked by :func:`check_yaml_events`, then
    into data. Both passes take time in the size of the file, which is bounded first.

    Raises:
        ConfigError: unreadable, too large, not UTF-8, malformed, or beyond a bound
    """
    raw = read_bounded(path, MAX_YAML_BYTES, what)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(path, "", raw[max(0, exc.start - 20):exc.start + 20], f"not UTF-8: {exc.reason}") from None
    try:
        check_yaml_events(yaml.parse(text, Loader=_Loader), path)
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        raise ConfigError(path, "", text[:80], f"malformed YAML: {exc}") from None


# -------------------------------------------------------------------------------- XML


def read_xml(path: str | Path, what: str = "XML file") -> ET.Element:
    """Read and parse an XML file within the bounds of this module; its root element.

    The bytes are bounded first (:data:`MAX_XML_BYTES`), must be UTF-8, a DTD is refused (entities are the
    XML alias bomb, and no tree file needs one), then the document streams through a pull
    parser that stops at :data:`MAX_XML_DEPTH` levels or :data:`MAX_XML_ELEMENTS` elements,
    before more of the tree is built.

    Raises:
        ConfigError: unreadable, too large, malformed, with a DTD, or beyond a bound
    """
    raw = read_bounded(path, MAX_XML_BYTES, what)
    try:
        raw.decode("utf-8")  # so that the search for a DTD below cannot miss one in UTF-16
    except UnicodeDecodeError as exc:
        raise ConfigError(path, "", raw[max(0, exc.start - 20):exc.start + 20], f"not UTF-8: {exc.reason}") from None
    if b"<!DOCTYPE" in raw:
        raise ConfigError(path, "", "<!DOCTYPE", f"{what} with a DTD (entities are not accepted)")
    parser: ET.XMLPullParser = ET.XMLPullParser(events=("start", "end"))
    depth = elements = 0
    root: ET.Element | None = None
    try:
        for offset in range(0, max(len(raw), 1), _READ_CHUNK):
            parser.feed(raw[offset:offset + _READ_CHUNK])
            for kind, elem in parser.read_events():  # type: ignore[misc]  # (event, Element) pairs
                if kind == "end":
                    depth -= 1
                    continue
                depth += 1
                elements += 1
                root = elem if root is None else root  # type: ignore[assignment]
                if depth > MAX_XML_DEPTH:
                    raise ConfigError(path, "", depth, f"{what} nested deeper than {MAX_XML_DEPTH} elements")
                if elements > MAX_XML_ELEMENTS:
                    raise ConfigError(path, "", elements, f"{what} with more than {MAX_XML_ELEMENTS} elements")
        parser.close()
    except ET.ParseError as exc:
        raise ConfigError(path, "", str(path), f"malformed XML: {exc}") from None
    if root is None:
        raise ConfigError(path, "", str(path), f"malformed XML: {what} holds no element")
    return root
