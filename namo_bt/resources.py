"""Where the shipped data lives: ``configs/`` and ``trees/`` from a checkout or an installed wheel."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent


def _data_dir(checkout_name: str, installed_name: str) -> Path:
    """Return the checkout's folder in a checkout, else the folder the wheel installed.

    A checkout is told by its ``pyproject.toml``: an installed ``namo_bt`` sits in
    ``site-packages``, where another distribution may well have put a ``configs/``. The wheel
    installs the data inside the package (``namo_bt/configs``, ``namo_bt/trees_data``), so the
    installed folder is a plain directory next to this file; ``importlib.resources.files`` would
    give a ``MultiplexedPath`` for these namespace packages, which is no path.
    """
    if (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / checkout_name).is_dir():
        return _CHECKOUT / checkout_name
    return _PACKAGE / installed_name


def configs_dir() -> Path:
    """The folder holding robot, estimator, world, scenario and Zenoh configuration files."""
    return _data_dir("configs", "configs")


def trees_dir() -> Path:
    """The folder holding the mission trees (BehaviorTree.CPP v4 XML)."""
    return _data_dir("trees", "trees_data")


def config_path(*parts: str) -> Path:
    """A path inside ``configs/``, e.g. ``config_path("worlds", "room.yaml")``."""
    return configs_dir().joinpath(*parts)
