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
        # only the robot process reads it: its exit 2 is namo-mission's, naming the file
        (["--truth-config", "/nonexistent/robot-truth.yaml"], "/nonexistent/robot-truth.yaml"),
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


def test_a_bad_truth_value_names_file_field_and_value(tmp_path):
    bad = tmp_path / "robot-truth.yaml"
    bad.write_text("base:\n  slip_per_kg: 0.5\n")
    r = _run("namo-mission", "--truth-config", str(bad), "--out", str(tmp_path / "run"))
    assert r.returncode == 2, r.stderr
    assert str(bad) in r.stderr and "base.slip_per_kg" in r.stderr and "0.5" in r.stderr
    assert "Traceback" not in r.stderr


def test_an_old_robot_yaml_with_a_truth_field_exits_2_saying_where_it_went(tmp_path):
    import yaml

    from namo_bt.config import config_path

    data = yaml.safe_load(config_path("robot.yaml").read_text())
    data["base"]["slip_per_kg"] = 0.004
    old = tmp_path / "robot.yaml"
    old.write_text(yaml.safe_dump(data))
    r = _run("namo-mission", "--robot-config", str(old), "--out", str(tmp_path / "run"))
    assert r.returncode == 2, r.stderr
    assert str(old) in r.stderr and "base.slip_per_kg" in r.stderr and "robot-truth.yaml" in r.stderr


def test_collect_of_loaded_drives_refuses_the_protocols_seeds():
    r = _run("namo-bench", "collect", "--drives", "loaded", "--seed", "5")
    assert r.returncode == 2 and "--seed" in r.stderr and "1000" in r.stderr


def test_namo_bench_unknown_command_exits_2():
    r = _run("namo-bench", "teleport")
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_a_mission_says_on_the_console_what_it_lacks_and_what_it_learned_before(tmp_path):
    """No Graphviz on PATH, --gui without a display, success rates learned by earlier missions:
    each said on namo-mission's console, and every progress line on the mission clock."""
    import os

    from namo_bt.belief_store import BeliefStore

    state = tmp_path / "state"
    store = BeliefStore(state)
    store.record(7, True, (7.0, 3.0))
    store.close()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PATH"] = str(BIN)  # the venv's commands, and no Graphviz `dot`
    out = tmp_path / "run"
    r = subprocess.run([str(BIN / "namo-mission"), "--scenario", "room", "--seed", "1", "--gui",
                        "--state", str(state), "--out", str(out)], capture_output=True, text=True,
                       timeout=300, stdin=subprocess.DEVNULL, env=env)
    assert r.returncode in (0, 1), r.stderr
    assert "namo-mission: no Graphviz `dot` on PATH: tree.svg not written" in r.stderr
    assert (out / "tree.dot").is_file() and not (out / "tree.svg").exists()
    assert "namo-sim: warning: --gui without a display; running headless" in r.stderr
    assert (f"namo-mission: learned success rates from {state / 'beliefs.sqlite'}: "
            "class mo Beta(8, 3) after 1 attempts, MO 7 Beta(8, 3) after 1 attempts") in r.stdout
    progress = [line for line in r.stdout.splitlines() if line.startswith("[t=")]
    assert progress[0].startswith("[t=   0.00 s] mission_start:")
    assert not any("=," in line or line.endswith("=") for line in progress), progress
