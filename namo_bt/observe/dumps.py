"""The tree as a reader sees it: node labels, ``tree.dot`` / ``tree.svg`` and the text of
``snapshots.txt``.

py_trees' parser names every node with its full dotted path
(``mission.until_goal_reached.leg.navigate_or_handle_blockage.navigate.follow_path``); a reader
wants ``follow_path``. :func:`node_labels` gives each node its own name, and a dotted path only
as long as it takes to tell apart two nodes of the same name. The graph and the text use the same
labels, the same node marks and the same status marks, each file with a legend line.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import py_trees
from py_trees.common import Status

from namo_bt.behaviours.btcpp import NODE_KINDS, node_kind

#: the mark of each status, in ``snapshots.txt`` and ``namo-watch``
STATUS_MARKS = {Status.RUNNING: "*", Status.SUCCESS: "✓", Status.FAILURE: "✕", Status.INVALID: "-"}
STATUS_LEGEND = "status: [*] running, [✓] success, [✕] failure, [-] not ticked"
#: the marks of the node kinds (:data:`namo_bt.behaviours.btcpp.NODE_KINDS`)
NODE_LEGEND = "nodes: " + ", ".join(f"{k.mark} {k.name}" for k in NODE_KINDS)


def node_labels(root: py_trees.behaviour.Behaviour) -> dict[str, str]:
    """Full node name -> label: the node's own name (the last part of the dotted path), or the
    shortest tail of the path that no other node shares where two names collide."""
    names = [n.name for n in root.iterate()]
    labels = {}
    for name in names:
        parts = name.split(".")
        for k in range(1, len(parts) + 1):
            tail = ".".join(parts[-k:])
            if sum(1 for other in names if other == tail or other.endswith("." + tail)) == 1:
                break
        labels[name] = tail
    return labels


def status_mark(status: Status | str) -> str:
    """The mark of a status (an enum member or its value, as in ``bt/snapshot``)."""
    return STATUS_MARKS.get(Status(status), "?")


def snapshot_text(root: py_trees.behaviour.Behaviour, labels: dict[str, str]) -> str:
    """The tree with statuses, one node a line, children indented under their parent:
    ``{-} leg [*] -- feedback``."""
    lines = []

    def visit(node, depth: int) -> None:
        feedback = f" -- {node.feedback_message}" if node.feedback_message else ""
        lines.append(f"{'    ' * depth}{node_kind(node).mark} {labels[node.name]} "
                     f"[{status_mark(node.status)}]{feedback}")
        for child in node.children:
            visit(child, depth + 1)

    visit(root, 0)
    return "\n".join(lines)


def snapshots_header(tree_name: str) -> str:
    """The first lines of ``snapshots.txt``: what the tree is and what its marks mean."""
    return (f"# tree {tree_name}: the tree after each tick that changed a status "
            "(t: mission time, robot clock in brackets)\n"
            f"# {STATUS_LEGEND}\n# {NODE_LEGEND}\n"
            "# a node's name is its own; a dotted path only where two nodes share a name\n")


def _quote(text: str) -> str:
    """A DOT string: backslashes and quotes escaped, line breaks as ``\\n``."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def tree_dot(root: py_trees.behaviour.Behaviour, tree_name: str) -> str:
    """The tree as a Graphviz digraph named ``tree_name``: each node labelled with its name and
    its type, shaped by its kind, with a legend line of the shapes."""
    labels = node_labels(root)
    ids = {n.name: f"n{i}" for i, n in enumerate(root.iterate())}
    legend = ("shapes: " + ", ".join(f"{k.colour} {k.shape} {k.name}" for k in NODE_KINDS)
              + "; second line: the node's type")
    lines = [f"digraph {_quote(tree_name)} {{", "ordering=out;",
             f"graph [fontname=helvetica, fontsize=10, labelloc=b, label={_quote(tree_name + ' — ' + legend)}];",
             "node [fontname=helvetica, fontsize=9, style=filled];"]
    for node in root.iterate():
        kind = node_kind(node)
        label = f"{labels[node.name]}\n{type(node).__name__}"
        lines.append(f"{ids[node.name]} [label={_quote(label)}, shape={kind.shape}, fillcolor={kind.colour}];")
        lines.extend(f"{ids[node.name]} -> {ids[c.name]};" for c in node.children)
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_tree_dot(root: py_trees.behaviour.Behaviour, tree_name: str, dot: Path,
                   say=print) -> bool:
    """Write ``dot`` and, where Graphviz is installed, ``tree.svg`` beside it; ``say`` tells
    the console when it is not (or fails). True when the SVG was written."""
    dot.write_text(tree_dot(root, tree_name))
    exe = shutil.which("dot")
    svg = dot.with_suffix(".svg")
    if exe is None:
        say(f"namo-mission: no Graphviz `dot` on PATH: {svg.name} not written "
            "(apt-get install graphviz); tree.dot is there")
        return False
    done = subprocess.run([exe, "-Tsvg", str(dot), "-o", str(svg)], check=False, timeout=60,
                          capture_output=True, text=True)
    if done.returncode != 0:
        say(f"namo-mission: Graphviz failed on {dot.name}: {done.stderr.strip()[:200]}")
        return False
    return True
