"""Where the shipped data lives: ``configs/`` and ``trees/`` from a checkout or an installed wheel."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parent.parent


def _data_dir(checkout_name: str, package: str) -> Path:
    """Return the checkout's folder when it exists, else the installed package data."""
    candidate = _CHECKOUT / checkout_name
    if candidate.is_dir():
        return candidate
    return Path(str(resources.files(package)))


def configs_dir() -> Path:
    """The folder holding robot, estimator, world, scenario and Zenoh configuration files."""
    return _data_dir("configs", "namo_bt.configs")


def trees_dir() -> Path:
    """The folder holding the mission trees (BehaviorTree.CPP v4 XML)."""
    return _data_dir("trees", "namo_bt.trees_data")


def config_path(*parts: str) -> Path:
    """A path inside ``configs/``, e.g. ``config_path("worlds", "room.yaml")``."""
    return configs_dir().joinpath(*parts)
