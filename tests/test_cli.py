"""namo-mission and namo-bench on bad input: exit 2, the file and the problem named, no traceback,
and no robot process left behind."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from namo_bt.trees import trees_dir

BIN = Path(sys.executable).parent


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / args[0]), *args[1:]], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def _no_sim_left() -> bool:
    out = subprocess.run(["pgrep", "-f", "namo-sim.*--scenario nosuch"], capture_output=True, text=True)
    return out.stdout.strip() == ""


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--scenario", "nosuch"], "nosuch"),
        (["--strategy", "clever"], "strategy"),
        (["--tree", "/nonexistent/tree.xml"], "no such tree file"),
        (["--robot-config", "/nonexistent/robot.yaml"], "robot.yaml"),
        (["--seed", "minus-one"], "seed"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(args, needle, tmp_path):
    r = _run("namo-mission", *args, "--out", str(tmp_path / "run"))
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert _no_sim_left()


def test_malformed_tree_and_unknown_node(tmp_path):
    good = (trees_dir() / "namounc.xml").read_text()
    cases = {
        "broken.xml": good[: len(good) // 2],
        "unknown.xml": good.replace("<AtGoal", "<Teleport").replace("/AtGoal", "/Teleport"),
        "badport.xml": good.replace('strategy="laplace"', 'strategy="laplace" colour="red"'),
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        r = _run("namo-mission", "--tree", str(path), "--out", str(tmp_path / name / "run"))
        assert r.returncode == 2, (name, r.stderr)
        assert name in r.stderr and "Traceback" not in r.stderr, (name, r.stderr)


def test_bad_config_values_name_the_field(tmp_path):
    bad = tmp_path / "estimators.yaml"
    bad.write_text("max_attempts: 0\n")
    r = _run("namo-mission", "--estimator-config", str(bad), "--out", str(tmp_path / "run"))
    assert r.returncode == 2
    assert "max_attempts" in r.stderr and str(bad) in r.stderr


def test_namo_bench_unknown_command_exits_2():
    r = _run("namo-bench", "teleport")
    assert r.returncode == 2 and "invalid choice" in r.stderr
