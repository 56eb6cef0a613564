"""The project installed as a user installs it: a wheel built from this checkout, installed
(with its dependencies, from the package registries) into a fresh virtual environment, runs its
four console scripts and one lockstep room mission from a folder that is not the checkout.

No editable install, no ``PYTHONPATH``: the shipped configs and trees must come from the
installed package, and the robot process's code must be ``namo_sim`` (a top-level ``sim`` would
collide with other distributions)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _clean_env(home: Path) -> dict[str, str]:
    """The environment of a user's shell: no PYTHONPATH into the checkout, its own state folder."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "NAMO_STATE")}
    env["NAMO_STATE"] = str(home / "state")
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path, dict[str, str]]:
    """(the fresh venv's bin folder, a working folder outside the checkout, the environment)."""
    top = tmp_path_factory.mktemp("install")
    wheels = top / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", str(ROOT), "-w", str(wheels)],
                   check=True, capture_output=True, timeout=300, cwd=top)
    wheel = next(wheels.glob("namo_bt-*.whl"))
    venv = top / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, capture_output=True, timeout=120)
    env = _clean_env(top)
    done = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", str(wheel)],
                          capture_output=True, text=True, timeout=900, env=env, cwd=top)
    assert done.returncode == 0, done.stderr[-3000:]
    work = top / "elsewhere"
    work.mkdir()
    return venv / "bin", work, env


@pytest.mark.timeout(1200)
def test_the_wheel_installs_namo_sim_not_sim_and_data_inside_the_package(installed):
    bin_dir, work, env = installed
    probe = ("import importlib.util, json, namo_bt.resources as r; "
             "print(json.dumps({'sim': importlib.util.find_spec('sim') is not None, "
             "'namo_sim': importlib.util.find_spec('namo_sim') is not None, "
             "'configs': str(r.configs_dir()), 'trees': str(r.trees_dir()), "
             "'robot': r.config_path('robot.yaml').is_file()}))")
    done = subprocess.run([str(bin_dir / "python"), "-c", probe], capture_output=True, text=True,
                          timeout=120, env=env, cwd=work, check=True)
    found = json.loads(done.stdout)
    site = str(bin_dir.parent / "lib")
    assert found["namo_sim"] and not found["sim"]
    assert found["configs"].startswith(site) and found["trees"].startswith(site)
    assert found["robot"]
    assert not found["configs"].startswith(str(ROOT))


@pytest.mark.timeout(1200)
@pytest.mark.parametrize("script", ["namo-mission", "namo-sim", "namo-watch", "namo-bench"])
def test_each_console_script_runs_from_another_folder(installed, script):
    bin_dir, work, env = installed
    done = subprocess.run([str(bin_dir / script), "--help"], capture_output=True, text=True,
                          timeout=120, env=env, cwd=work)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "usage:" in done.stdout


@pytest.mark.timeout(1200)
def test_a_lockstep_room_mission_reaches_its_goal_from_another_folder(installed):
    bin_dir, work, env = installed
    done = subprocess.run([str(bin_dir / "namo-mission"), "--scenario", "room", "--seed", "1", "--fresh",
                           "--clock", "lockstep"],
                          capture_output=True, text=True, timeout=600, env=env, cwd=work)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-2000:])
    reports = list((work / "runs").glob("*/report.json"))
    assert len(reports) == 1, reports
    report = json.loads(reports[0].read_text())
    assert report["success"] is True
    assert report["contacts"] == [] and report["collisions"] == 0
