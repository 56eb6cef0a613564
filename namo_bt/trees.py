"""Mission trees from ``trees/*.xml`` (BehaviorTree.CPP v4) with py_trees' own parser.

:func:`load_tree` checks the file first (within the bounds of :func:`namo_bt.inputs.read_xml`,
well-formed XML, ``BTCPP_format="4"``, a main tree, only known nodes, every node named, no
unknown attribute, no SubTree cycle, within the node and depth limits with SubTrees inlined), then hands it to
``py_trees.parsers.behaviour_tree_xml.parse_behaviour_tree_xml`` with an explicit node registry:
the BT.CPP control nodes of :mod:`namo_bt.behaviours.btcpp` plus the mission's leaves, with
their dependencies (robot clock, mission context) injected by ``functools.partial``. Any problem
is a :class:`TreeError` naming the file, the node and the problem.

:func:`tree_nodes_model` generates the ``<TreeNodesModel>`` that Groot2 needs from the leaves'
ports; :func:`check_tree_nodes_model` tells whether a file's copy is up to date.
"""

from __future__ import annotations

import functools
import inspect
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Mapping

import py_trees
from py_trees.parsers import behaviour_tree_xml

from namo_bt.behaviours.btcpp import BUILTIN_NODES, Sleep, Timeout, btcpp_type
from namo_bt.config import ConfigError
from namo_bt.inputs import MAX_XML_DEPTH, MAX_XML_ELEMENTS, read_xml
from namo_bt.resources import trees_dir

STRUCTURAL_TAGS = {"BehaviorTree", "SubTree", "TreeNodesModel"}
#: blackboard entries the mission writes before the first tick (``{max_attempts}`` in a file)
MISSION_KEYS = frozenset({"max_attempts", "max_decisions", "forced_choices"})


class TreeError(ConfigError):
    """A tree file is malformed or names something the executive does not know."""

    def __init__(self, file: str | Path, node: str, problem: str, value: Any = None):
        super().__init__(file, node, value, problem)


def node_registry(clock, leaves: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The parser's registry: BT.CPP control nodes (``Timeout`` on ``clock``) plus ``leaves``.

    Args:
        clock: callable returning the robot clock [s]
        leaves: tag -> class or ``functools.partial`` of a :class:`PortsMixin` behaviour
    """
    registry: dict[str, Any] = dict(BUILTIN_NODES)
    registry["Timeout"] = functools.partial(Timeout, clock=clock)
    registry["Sleep"] = functools.partial(Sleep, clock=clock)
    for tag, entry in (leaves or {}).items():
        if tag in BUILTIN_NODES:
            raise ValueError(f"leaf tag {tag!r} shadows a BT.CPP built-in node")
        registry[tag] = entry
    return registry


def _node_class(entry: Any) -> Any:
    """The behaviour class of a registry entry (a class or a ``functools.partial`` of one)."""
    return entry.func if isinstance(entry, functools.partial) else entry


_NOT_ATTRIBUTES = ("self", "name", "child", "children", "behaviour_class_name", "context", "clock")


def _parameters(cls: Any) -> dict[str, inspect.Parameter]:
    """Constructor parameters that XML attributes set (BT.CPP treats them as input ports)."""
    params = inspect.signature(cls.__init__).parameters
    return {n: p for n, p in params.items() if n not in _NOT_ATTRIBUTES
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}


def _accepted_attributes(entry: Any) -> set[str]:
    cls = _node_class(entry)
    injected = set(entry.keywords) if isinstance(entry, functools.partial) else set()
    names = set(cls.input_ports()) | set(cls.output_ports()) | {"name"}
    return names | {p for p in _parameters(cls) if p not in injected}


def _describe(elem: ET.Element, trail: str) -> str:
    label = elem.get("name") or elem.get("ID")
    here = f"{elem.tag}[{label}]" if label else elem.tag
    return f"{trail}/{here}" if trail else here


def _check_node(file: Path, elem: ET.Element, trail: str, registry: Mapping[str, Any],
                tree_ids: set[str]) -> None:
    where = _describe(elem, trail)
    if elem.tag == "SubTree":
        if elem.get("ID") not in tree_ids:
            raise TreeError(file, where, "SubTree refers to an unknown BehaviorTree ID", elem.get("ID"))
        if not elem.get("name"):
            raise TreeError(file, where, "every node must be named (add name=...)")
        return
    if elem.tag not in registry:
        known = sorted(registry)
        raise TreeError(file, where, f"unknown tree node; known nodes: {known}", elem.tag)
    if not elem.get("name"):
        raise TreeError(file, where, "every node must be named (add name=...)")
    entry = registry[elem.tag]
    accepted = _accepted_attributes(entry)
    for key, value in elem.attrib.items():
        if key not in accepted:
            raise TreeError(file, f"{where}@{key}", f"unknown attribute; accepted: {sorted(accepted)}",
                            value)
    cls = _node_class(entry)
    children = list(elem)
    if issubclass(cls, py_trees.decorators.Decorator) and len(children) != 1:
        raise TreeError(file, where, "a decorator needs exactly one child", len(children))
    if issubclass(cls, py_trees.composites.Composite) and not children:
        raise TreeError(file, where, "a control node needs at least one child")
    if not issubclass(cls, (py_trees.decorators.Decorator, py_trees.composites.Composite)) and children:
        raise TreeError(file, where, "a leaf cannot have children", len(children))
    for child in children:
        _check_node(file, child, where, registry, tree_ids)


def _read_tree_xml(path: Path) -> ET.Element:
    """A tree file's root element, read within the bounds of :func:`namo_bt.inputs.read_xml`
    (size, nesting, element count, no DTD); a problem is a :class:`TreeError`."""
    try:
        return read_xml(path, "tree file")
    except TreeError:
        raise
    except ConfigError as exc:
        raise TreeError(path, exc.field, exc.problem, exc.value) from None


def check_tree_file(path: str | Path, registry: Mapping[str, Any]) -> ET.Element:
    """Validate a tree file against ``registry``; return its XML root."""
    path = Path(path)
    root = _read_tree_xml(path)
    if root.tag != "root":
        raise TreeError(path, root.tag, "the document element must be <root>", root.tag)
    if root.get("BTCPP_format") != "4":
        raise TreeError(path, "root@BTCPP_format", "must be \"4\"", root.get("BTCPP_format"))
    trees = root.findall("BehaviorTree")
    ids = [t.get("ID") for t in trees]
    if not trees or None in ids:
        raise TreeError(path, "BehaviorTree", "need at least one <BehaviorTree ID=...>")
    if len(set(ids)) != len(ids):
        raise TreeError(path, "BehaviorTree", "duplicate BehaviorTree ID", ids)
    main = root.get("main_tree_to_execute")
    if main not in ids:
        raise TreeError(path, "root@main_tree_to_execute", f"must name one of {ids}", main)
    for child in root:
        if child.tag not in ("BehaviorTree", "TreeNodesModel"):
            raise TreeError(path, child.tag, "unexpected top-level element", child.tag)
    for tree in trees:
        body = list(tree)
        if len(body) != 1:
            raise TreeError(path, _describe(tree, ""), "a BehaviorTree holds exactly one root node",
                            len(body))
        _check_node(path, body[0], _describe(tree, ""), registry, {i for i in ids if i is not None})
    check_subtrees(path, root, str(main))
    check_dataflow(path, root, registry)
    return root


def _subtree_uses(body: ET.Element) -> tuple[int, int, list[tuple[int, str]]]:
    """A BehaviorTree's own nodes, its own depth, and its SubTree references as
    ``(depth of the SubTree element, tree ID)``; SubTree elements count as nodes of their own."""
    nodes, depth, uses = 0, 0, []
    stack = [(body, 1)]  # no recursion: read_xml bounded the depth, this bounds nothing more
    while stack:
        elem, level = stack.pop()
        nodes += 1
        depth = max(depth, level)
        if elem.tag == "SubTree":
            uses.append((level, str(elem.get("ID"))))
        stack.extend((child, level + 1) for child in elem)
    return nodes, depth, uses


def check_subtrees(path: str | Path, root: ET.Element, main: str, max_nodes: int = MAX_XML_ELEMENTS,
                   max_depth: int = MAX_XML_DEPTH) -> None:
    """The main tree with every SubTree inlined (as py_trees' parser builds it) is finite and
    within ``max_depth`` levels and ``max_nodes`` nodes (by default the bounds of a tree file,
    :data:`~namo_bt.inputs.MAX_XML_DEPTH` and :data:`~namo_bt.inputs.MAX_XML_ELEMENTS`); else a
    :class:`TreeError` naming the file and, for a SubTree cycle, the chain of tree IDs
    (``Main -> Loop -> Main``). A few SubTrees that each use the next several times grow a
    tree exponentially: the count is of the inlined tree, computed per tree ID once."""
    bodies = {str(t.get("ID")): _subtree_uses(t[0]) for t in root.findall("BehaviorTree") if len(t)}
    sizes: dict[str, tuple[int, int]] = {}  # tree ID -> (inlined nodes, inlined depth)

    def inlined(tree_id: str, chain: list[str]) -> tuple[int, int]:
        if tree_id in chain:
            cycle = " -> ".join(chain[chain.index(tree_id):] + [tree_id])
            raise TreeError(path, f"BehaviorTree[{tree_id}]", f"SubTree cycle: {cycle}", cycle)
        if tree_id not in sizes:
            if len(chain) > max_depth:  # each SubTree is a level: deeper is too deep anyway
                raise TreeError(path, f"BehaviorTree[{tree_id}]",
                                f"SubTrees nested deeper than {max_depth} levels", " -> ".join(chain))
            nodes, depth, uses = bodies[tree_id]
            for level, sub in uses:
                sub_nodes, sub_depth = inlined(sub, chain + [tree_id])
                nodes = min(nodes + sub_nodes, max_nodes + 1)  # no huge integers
                depth = max(depth, level + sub_depth)
            sizes[tree_id] = (nodes, depth)
        return sizes[tree_id]

    for tree_id in bodies:  # every tree, used or not: a cycle is an error anywhere
        nodes, depth = inlined(tree_id, [])
        if tree_id != main:
            continue
        if nodes > max_nodes:
            raise TreeError(path, f"BehaviorTree[{main}]",
                            f"more than {max_nodes} nodes with its SubTrees inlined", nodes)
        if depth > max_depth:
            raise TreeError(path, f"BehaviorTree[{main}]",
                            f"deeper than {max_depth} levels with its SubTrees inlined", depth)


def _blackboard_key(value: str | None) -> str | None:
    """``"{key}"`` -> ``"key"``; a literal value -> None."""
    if value is not None and len(value) > 2 and value[0] == "{" and value[-1] == "}":
        return value[1:-1]
    return None


def _required_inputs(cls: Any, attributes: Mapping[str, str]) -> set[str]:
    """The input ports a node needs wired: its own rule, or every required port without default."""
    rule = getattr(cls, "required_inputs", None)
    if rule is not None:
        return set(rule(dict(attributes)))
    return {n for n, info in cls.input_ports().items() if info.required and not info.has_default}


def check_dataflow(path: str | Path, root: ET.Element, registry: Mapping[str, Any]) -> None:
    """Every input a node reads is wired, and every ``{key}`` it reads is written by an output
    port of some node of the file (or by the mission, :data:`MISSION_KEYS`); else a
    :class:`TreeError` naming the node, the port and the key. So a removed or rewired node is a
    load-time error, not a misbehaviour at run time."""
    nodes: list[tuple[ET.Element, str, Any]] = []

    def walk(elem: ET.Element, trail: str) -> None:
        where = _describe(elem, trail)
        if elem.tag in registry:
            nodes.append((elem, where, _node_class(registry[elem.tag])))
        for child in elem:
            walk(child, where)

    for tree in root.findall("BehaviorTree"):
        for body in tree:
            walk(body, _describe(tree, ""))
    written = set(MISSION_KEYS)
    for elem, _, cls in nodes:
        if hasattr(cls, "output_ports"):
            written |= {k for p in cls.output_ports() if (k := _blackboard_key(elem.get(p)))}
    for elem, where, cls in nodes:
        if not hasattr(cls, "input_ports"):
            continue
        for port in sorted(_required_inputs(cls, elem.attrib)):
            if elem.get(port) is None:
                raise TreeError(path, f"{where}@{port}", "required input port is not wired")
        for port in sorted(cls.input_ports()):
            key = _blackboard_key(elem.get(port))
            if key is not None and key not in written:
                raise TreeError(path, f"{where}@{port}",
                                "no node of the tree writes this input (an output port wired to it)",
                                elem.get(port))


def load_tree(path: str | Path, registry: Mapping[str, Any],
              inputs: Mapping[str, str] | None = None) -> py_trees.behaviour.Behaviour:
    """Check ``path`` and build its main tree with py_trees' parser.

    Args:
        path: a tree file, or the stem of one in ``trees/`` (``"namounc"``)
        registry: from :func:`node_registry`
        inputs: port values for the main tree's attributes (strings, as in XML)
    """
    path = resolve_tree_path(path)
    return build_tree(path, check_tree_file(path, registry), registry, inputs)


def build_tree(path: str | Path, root: ET.Element, registry: Mapping[str, Any],
               inputs: Mapping[str, str] | None = None) -> py_trees.behaviour.Behaviour:
    """Build the main tree of ``root``, the checked XML of ``path`` (:func:`check_tree_file`),
    with py_trees' parser. The parser reads a file by its path: it is given a private copy of
    the checked elements, not ``path`` again, so a file swapped in after the check (bigger,
    deeper, other nodes) is never what is built."""
    path = Path(path)
    try:
        with tempfile.TemporaryDirectory(prefix="namo-tree-") as tmp:
            checked = Path(tmp) / "checked.xml"
            checked.write_bytes(ET.tostring(root, encoding="utf-8"))
            return behaviour_tree_xml.parse_behaviour_tree_xml(
                str(checked), node_registry=dict(registry), input_mappings=dict(inputs or {}))
    except (ValueError, KeyError, TypeError, RuntimeError, AssertionError,
            NotImplementedError, behaviour_tree_xml.XMLParserError) as exc:
        raise TreeError(path, "", f"py_trees parser: {exc}") from None


def main_tree_id(path: str | Path) -> str:
    """The ID of the tree a file runs (``main_tree_to_execute``), which names its dumps."""
    return str(_read_tree_xml(Path(path)).get("main_tree_to_execute") or Path(path).stem)


def resolve_tree_path(name: str | Path) -> Path:
    """A tree name (``namounc``) or file path to an existing file."""
    path = Path(name)
    if path.suffix != ".xml" and not path.exists():
        path = trees_dir() / f"{name}.xml"
    if not path.exists():  # anything else that is not a regular file: read_xml says what it is
        known = sorted(p.stem for p in trees_dir().glob("*.xml"))
        raise TreeError(path, "", f"no such tree file; shipped trees: {known}", str(name))
    return path


# ------------------------------------------------------------------------ TreeNodesModel


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def tree_nodes_model(registry: Mapping[str, Any]) -> ET.Element:
    """``<TreeNodesModel>`` for every non-built-in node of ``registry``, ports with types and docs."""
    model = ET.Element("TreeNodesModel")
    for tag in sorted(t for t in registry if t not in BUILTIN_NODES):
        cls = _node_class(registry[tag])
        node = ET.SubElement(model, btcpp_type(cls), ID=tag)
        for param, info in sorted(_parameters(cls).items()):
            attrs = {"name": param, "type": _type_name(info.annotation)}
            if info.default is not inspect.Parameter.empty:
                attrs["default"] = str(info.default)
            ET.SubElement(node, "input_port", attrs).text = "node parameter"
        for direction, ports in (("input_port", cls.input_ports()), ("output_port", cls.output_ports())):
            for port, info in sorted(ports.items()):
                attrs = {"name": port, "type": _type_name(info.data_type)}
                if info.has_default:
                    attrs["default"] = str(info.default_value)
                elem = ET.SubElement(node, direction, attrs)
                elem.text = info.description or None
    return model


def _canonical(elem: ET.Element | None) -> str:
    if elem is None:
        return ""
    copy = ET.fromstring(ET.tostring(elem))
    for e in copy.iter():
        e.tail = None
        if e.text is not None and not e.text.strip():
            e.text = None
        elif e.text is not None:
            e.text = e.text.strip()
    return ET.tostring(copy, encoding="unicode")


def check_tree_nodes_model(path: str | Path, registry: Mapping[str, Any]) -> bool:
    """True when the file's ``<TreeNodesModel>`` equals the one generated from ``registry``."""
    root = _read_tree_xml(Path(path))
    return _canonical(root.find("TreeNodesModel")) == _canonical(tree_nodes_model(registry))


def write_tree_nodes_model(path: str | Path, registry: Mapping[str, Any]) -> None:
    """Replace (or add) the file's ``<TreeNodesModel>`` with the generated one."""
    path = Path(path)
    tree = ET.parse(path, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    root = tree.getroot()
    old = root.find("TreeNodesModel")
    if old is not None:
        root.remove(old)
    root.append(tree_nodes_model(registry))
    ET.indent(tree, space="  ")
    tree.write(path, encoding="unicode", xml_declaration=True)
    with open(path, "a", encoding="utf-8") as handle:
        handle.write("\n")

