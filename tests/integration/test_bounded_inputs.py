"""Hostile input files as real files: alias bombs, oversized and endless files, FIFOs,
directories, deep and huge trees, SubTree cycles. Each is refused with a ConfigError naming the
file and the bound exceeded, within a second and in bounded memory: every bomb is loaded in a
child process under RLIMIT_AS = 1 GiB that reports its load time and peak memory; the commands
(namo-mission, namo-sim) exit 2 on them with one line and no traceback, under the same limit."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from namo_bt import inputs, trees
from namo_bt.config import ConfigError, config_path, read_yaml
from namo_bt.inputs import check_yaml_events

BIN = Path(sys.executable).parent
MEMORY_LIMIT = 1 << 30  # [B] RLIMIT_AS of every child: the acceptance's "below 1 GB"
LOAD_SECONDS = 1.0  # the bound on refusing a file, measured inside the child
BASE_SCENARIO = config_path("scenarios", "warehouse-AB.yaml").read_text()
TREE_HEAD = '<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main">'
TREE_TAIL = "</BehaviorTree></root>"


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _load_in_child(loader: str, path: Path) -> dict:
    """Load ``path`` with ``loader`` (``scenario``, ``yaml`` or ``tree``) in a child under the
    memory limit; its ``{error, seconds, peak_mb}`` (``error`` None when it loaded)."""
    code = textwrap.dedent(f"""
        import json, resource, sys, time
        from namo_bt import trees, world
        from namo_bt.behaviours.registry import mission_leaves
        from namo_bt.config import ConfigError, read_yaml
        registry = trees.node_registry(lambda: 0.0, mission_leaves(context=None))
        load = {{"scenario": world.load_scenario, "yaml": read_yaml,
                 "tree": lambda p: trees.load_tree(p, registry)}}[{loader!r}]
        t0 = time.perf_counter()
        try:
            load({str(path)!r})
            error = None
        except ConfigError as exc:
            error = str(exc)
        seconds = time.perf_counter() - t0
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(json.dumps({{"error": error, "seconds": seconds, "peak_mb": peak}}))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       preexec_fn=_limit_memory)
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout.strip().splitlines()[-1])
    print(f"{path.name}: {result}")  # the measurements, with pytest -s
    return result


def _assert_refused(result: dict, path: Path, *needles: str) -> None:
    assert result["error"] is not None, f"{path.name} was accepted"
    assert str(path) in result["error"], result["error"]
    for needle in needles:
        assert needle in result["error"], result["error"]
    assert len(result["error"]) < 600 and "\n" not in result["error"], "one short line, whatever the file holds"
    assert result["seconds"] < LOAD_SECONDS, f"{path.name}: refused after {result['seconds']:.2f} s"


def _laughs(levels: int = 9) -> list[str]:
    """A billion-laughs chain: level i is ten aliases of level i-1 (10^levels strings)."""
    out = ["&a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    out += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, levels)]
    return out


# ------------------------------------------------------------------------------ YAML


def test_an_alias_bomb_under_an_unknown_key_is_refused(tmp_path):
    path = tmp_path / "bomb-unknown.yaml"
    path.write_text(BASE_SCENARIO + "\nlaughs:\n" + "".join(f"  l{i}: {b}\n" for i, b in enumerate(_laughs())))
    assert path.stat().st_size < 2000
    _assert_refused(_load_in_child("scenario", path), path, "aliases expanded")


def test_an_alias_bomb_in_the_description_is_refused(tmp_path):
    path = tmp_path / "bomb-description.yaml"
    text = BASE_SCENARIO.replace("description:", "old_description:")
    path.write_text(text + "\ndescription:\n" + "".join(f"  - {b}\n" for b in _laughs()))
    _assert_refused(_load_in_child("scenario", path), path, "aliases expanded")


def test_a_recursive_alias_and_too_many_aliases_are_refused(tmp_path):
    recursive = tmp_path / "recursive.yaml"
    recursive.write_text("a: &loop [1, *loop]\n")
    with pytest.raises(ConfigError, match="alias inside its own anchor"):
        read_yaml(recursive)
    many = tmp_path / "many.yaml"
    many.write_text("x: &x 1\nys: [" + ", ".join(["*x"] * (inputs.MAX_YAML_ALIASES + 1)) + "]\n")
    with pytest.raises(ConfigError, match=f"more than {inputs.MAX_YAML_ALIASES} YAML aliases"):
        read_yaml(many)
    few = tmp_path / "few.yaml"
    few.write_text("x: &x 1\nys: [" + ", ".join(["*x"] * inputs.MAX_YAML_ALIASES) + "]\n")
    assert read_yaml(few)["ys"] == [1] * inputs.MAX_YAML_ALIASES, "a few aliases are fine"


def test_deep_yaml_nesting_is_refused(tmp_path):
    deep = tmp_path / "deep.yaml"
    depth = inputs.MAX_YAML_DEPTH + 1
    deep.write_text("".join("  " * i + f"k{i}:\n" for i in range(depth)) + "  " * depth + "leaf: 1\n")
    with pytest.raises(ConfigError, match="nested deeper than"):
        read_yaml(deep)
    flow = tmp_path / "flow.yaml"
    flow.write_text("x: " + "[" * 100_000 + "]" * 100_000 + "\n")
    _assert_refused(_load_in_child("yaml", flow), flow)


def test_an_oversized_yaml_is_refused_unread(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("# padding\n" * (inputs.MAX_YAML_BYTES // 10 + 1))
    with pytest.raises(ConfigError, match=f"larger than its limit of {inputs.MAX_YAML_BYTES} bytes") as err:
        read_yaml(big)
    assert err.value.value == big.stat().st_size, "refused on its size, before a byte was read"


@pytest.mark.parametrize("kind", ["device", "fifo", "directory"])
def test_only_regular_files_are_read(tmp_path, kind):
    if kind == "device":
        path = Path("/dev/zero")
    elif kind == "fifo":
        path = tmp_path / "fifo.yaml"
        os.mkfifo(path)  # no writer: an open without O_NONBLOCK would wait for ever
    else:
        path = tmp_path / "dir.yaml"
        path.mkdir()
    what = {"device": "a character device", "fifo": "a FIFO", "directory": "a directory"}[kind]
    for loader in ("scenario", "yaml", "tree"):
        _assert_refused(_load_in_child(loader, path), path, what)


@settings(max_examples=60, deadline=None)
@given(st.recursive(st.one_of(st.integers(), st.text(max_size=3), st.none()),
                    lambda inner: st.one_of(st.lists(inner, max_size=4),
                                            st.dictionaries(st.text(max_size=3), inner, max_size=4)),
                    max_leaves=20),
       st.integers(1, 4))
def test_the_expanded_size_counts_every_node_of_the_expansion(data, copies):
    """yaml.dump writes an object used twice as an anchor and aliases: the count of the event
    stream is the node count of the structure with every sharing undone."""
    shared = {"shared": data, "again": [data] * copies}

    def nodes(x) -> int:
        if isinstance(x, dict):
            return 1 + sum(1 + nodes(v) for v in x.values())  # a key is a node too
        if isinstance(x, list):
            return 1 + sum(nodes(v) for v in x)
        return 1

    text = yaml.dump(shared)
    assert check_yaml_events(yaml.parse(text), "<test>") == nodes(shared)
    assert yaml.safe_load(text) == shared


# ------------------------------------------------------------------------------ trees


def _sequence_tree(body: str) -> str:
    return f'{TREE_HEAD}<Sequence name="s">{body}</Sequence>{TREE_TAIL}'


def test_a_25_mb_tree_is_refused_by_its_size(tmp_path):
    path = tmp_path / "big.xml"
    node = '<AlwaysSuccess name="node%07d"/>'  # 34 bytes a node
    with path.open("w") as f:
        f.write(TREE_HEAD + '<Sequence name="s">')
        for start in range(0, 740_000, 10_000):
            f.write("".join(node % i for i in range(start, start + 10_000)))
        f.write("</Sequence>" + TREE_TAIL)
    size = path.stat().st_size
    assert size > 25_000_000
    # its size is known before a byte is read: the message gives it
    _assert_refused(_load_in_child("tree", path), path, f"larger than its limit of {inputs.MAX_XML_BYTES} bytes",
                    f"(got {size})")


def test_a_tree_with_too_many_nodes_within_the_size_is_refused(tmp_path):
    path = tmp_path / "many.xml"
    path.write_text(_sequence_tree("".join(f'<AlwaysSuccess name="n{i}"/>' for i in range(100_000))))
    assert path.stat().st_size < inputs.MAX_XML_BYTES
    _assert_refused(_load_in_child("tree", path), path, f"more than {inputs.MAX_XML_ELEMENTS} elements")


def test_a_100k_deep_tree_is_refused(tmp_path):
    n = 100_000
    path = tmp_path / "deep.xml"
    path.write_text(TREE_HEAD + "".join(f'<Sequence name="s{i}">' for i in range(n))
                    + '<AlwaysSuccess name="leaf"/>' + "</Sequence>" * n + TREE_TAIL)
    _assert_refused(_load_in_child("tree", path), path, f"nested deeper than {inputs.MAX_XML_DEPTH}")


def test_a_self_including_subtree_names_the_cycle(tmp_path):
    path = tmp_path / "self.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="Main">'
                    '<BehaviorTree ID="Main"><Sequence name="s"><SubTree ID="Loop" name="loop"/></Sequence>'
                    '</BehaviorTree><BehaviorTree ID="Loop"><Sequence name="t"><AlwaysSuccess name="a"/>'
                    '<SubTree ID="Main" name="again"/></Sequence></BehaviorTree></root>')
    _assert_refused(_load_in_child("tree", path), path, "SubTree cycle: Main -> Loop -> Main")
    itself = tmp_path / "itself.xml"
    itself.write_text(TREE_HEAD + '<Sequence name="s"><SubTree ID="Main" name="me"/></Sequence>' + TREE_TAIL)
    with pytest.raises(trees.TreeError, match="SubTree cycle: Main -> Main"):
        trees.load_tree(itself, trees.node_registry(lambda: 0.0))


def test_subtrees_that_multiply_are_counted_inlined(tmp_path):
    """T0 uses T1 ten times, T1 uses T2 ten times...: 13 small trees, 10^12 nodes inlined."""
    parts = ['<root BTCPP_format="4" main_tree_to_execute="T0">']
    for i in range(12):
        kids = "".join(f'<SubTree ID="T{i + 1}" name="k{j}"/>' for j in range(10))
        parts.append(f'<BehaviorTree ID="T{i}"><Sequence name="s{i}">{kids}</Sequence></BehaviorTree>')
    parts.append('<BehaviorTree ID="T12"><AlwaysSuccess name="leaf"/></BehaviorTree></root>')
    path = tmp_path / "fan.xml"
    path.write_text("".join(parts))
    _assert_refused(_load_in_child("tree", path), path, "nodes with its SubTrees inlined")


def test_a_small_subtree_dag_loads_and_is_counted_exactly(tmp_path):
    """Main (Sequence + 3 SubTree elements) uses Leaf (1 node) three times: 4 + 3 nodes."""
    path = tmp_path / "dag.xml"
    path.write_text('<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main">'
                    '<Sequence name="s">' + "".join(f'<SubTree ID="Leaf" name="u{i}"/>' for i in range(3))
                    + '</Sequence></BehaviorTree><BehaviorTree ID="Leaf"><AlwaysSuccess name="a"/>'
                    "</BehaviorTree></root>")
    root = inputs.read_xml(path)
    trees.check_subtrees(path, root, "Main", max_nodes=7)
    with pytest.raises(trees.TreeError, match="more than 6 nodes") as err:
        trees.check_subtrees(path, root, "Main", max_nodes=6)
    assert err.value.value == 7
    trees.check_subtrees(path, root, "Main", max_depth=3)  # Sequence, SubTree, AlwaysSuccess
    with pytest.raises(trees.TreeError, match="deeper than 2 levels"):
        trees.check_subtrees(path, root, "Main", max_depth=2)


def test_a_tree_with_a_dtd_is_refused(tmp_path):
    path = tmp_path / "dtd.xml"
    path.write_text('<?xml version="1.0"?><!DOCTYPE root [<!ENTITY a "aaaaaaaaaa">]>'
                    + _sequence_tree('<AlwaysSuccess name="&a;"/>'))
    with pytest.raises(trees.TreeError, match="DTD"):
        trees.load_tree(path, trees.node_registry(lambda: 0.0))


# ------------------------------------------------------------------------------ the commands


def _command(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / args[0]), *args[1:]], capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL, preexec_fn=_limit_memory)


def _assert_bad_input(r: subprocess.CompletedProcess, *needles: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr + r.stdout, r.stderr[-2000:]
    # pybullet's C library prints its banner on import (namo-sim); the rest is one line
    lines = [line for line in r.stderr.strip().splitlines() if not line.startswith("pybullet build time")]
    assert len(lines) == 1, r.stderr
    for needle in needles:
        assert needle in r.stderr, r.stderr


@pytest.mark.parametrize("program", ["namo-mission", "namo-sim"])
def test_the_commands_refuse_bombs_and_devices_with_exit_2(tmp_path, program):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BASE_SCENARIO + "\nlaughs:\n" + "".join(f"  l{i}: {b}\n" for i, b in enumerate(_laughs())))
    extra = ["--out", str(tmp_path / "run"), "--fresh"] if program == "namo-mission" else []
    for scenario, needle in ((bomb, "aliases expanded"), (Path("/dev/zero"), "character device")):
        _assert_bad_input(_command(program, "--scenario", str(scenario), *extra), str(scenario), needle)
    if program == "namo-mission":
        deep = tmp_path / "deep.xml"
        deep.write_text(TREE_HEAD + '<Sequence name="s">' * 1000 + "</Sequence>" * 1000 + TREE_TAIL)
        _assert_bad_input(_command(program, "--tree", str(deep), *extra), str(deep), "nested deeper")


@pytest.mark.parametrize("out", ["/proc/nope", "/dev/null/run"])
def test_an_out_that_cannot_be_created_exits_2_in_one_line(out):
    r = _command("namo-mission", "--scenario", "room", "--out", out, "--fresh")
    _assert_bad_input(r, out, "cannot write the run directory")
