"""The simulated robot's truth: ``configs/robot-truth.yaml``, read by the robot process only.

What a real robot shows only when measured: the localiser's error process, the lidar's and the
camera's noise, the drive's per-drive speed scale and yaw-rate bias and the load's slip. The
robot's spec (geometry, limits, nominal speeds, durations, sensor rates and mounts) is
:class:`namo_bt.config.RobotConfig`, which both processes read. The executive never imports this
module (an import-linter contract in ``pyproject.toml``: ``namo_bt`` imports nothing of ``sim``):
what it needs of these figures it gets on the wire (covariances) or measures
(:mod:`namo_bt.pricing.drive_model`). Validated like every config: a bad file raises
:class:`namo_bt.config.ConfigError` naming file, field and value (``namo-sim`` exits 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from namo_bt.config import config_path, load, spec

DEFAULT_TRUTH = "robot-truth.yaml"


@dataclass(frozen=True)
class BaseTruth:
    """How the drive misses its commands: each drive from rest has its own speed scale and
    yaw-rate bias; a carried MO slows the linear speed by ``slip_per_kg`` per kg."""

    speed_scale_sigma: float = spec(0.06, lo=0.0, hi=0.5,
                                    doc="std of the per-drive ratio of true to commanded speed")
    yaw_rate_bias_sigma: float = spec(0.02, lo=0.0, hi=1.0, unit="rad/s",
                                      doc="std of the per-drive yaw-rate bias while moving")
    slip_per_kg: float = spec(0.004, lo=0.0, hi=0.02, unit="1/kg",
                              doc="linear speed lost per kg of the carried MO")


@dataclass(frozen=True)
class LocalisationTruth:
    """Localisation error: a first-order Gauss-Markov process of stationary standard deviations
    ``sigma_xy``, ``sigma_theta`` and correlation time ``correlation_time`` (0: white, a fresh
    error every message), plus white jitter; the covariance published is its stationary one."""

    sigma_xy: float = spec(0.025, lo=0.0, hi=1.0, unit="m")
    sigma_theta: float = spec(0.014, lo=0.0, hi=1.0, unit="rad")
    correlation_time: float = spec(2.5, lo=0.0, hi=600.0, unit="s",
                                   doc="of the drifting error (0: white noise, the ideal localiser)")
    jitter_xy: float = spec(0.005, lo=0.0, hi=1.0, unit="m", doc="white noise on top of the drift")
    jitter_theta: float = spec(0.002, lo=0.0, hi=1.0, unit="rad")


@dataclass(frozen=True)
class LidarTruth:
    """Range noise of the lidar."""

    sigma: float = spec(0.01, lo=0.0, hi=1.0, unit="m")


@dataclass(frozen=True)
class CameraTruth:
    """Noise of the ArUco range and bearing, and the covariance each detection states."""

    sigma_range_base: float = spec(0.02, lo=0.0, hi=1.0, unit="m", doc="σ_d = base + per_m·d")
    sigma_range_per_m: float = spec(0.01, lo=0.0, hi=1.0, unit="m/m")
    sigma_bearing: float = spec(0.01745, lo=0.0, hi=1.0, unit="rad", doc="σ_φ (1° default)")


@dataclass(frozen=True)
class RobotTruth:
    """``configs/robot-truth.yaml``: the simulated robot's noise, drift and slip."""

    base: BaseTruth = field(default_factory=BaseTruth)
    localisation: LocalisationTruth = field(default_factory=LocalisationTruth)
    lidar: LidarTruth = field(default_factory=LidarTruth)
    camera: CameraTruth = field(default_factory=CameraTruth)


def load_truth_config(path: str | Path | None = None) -> RobotTruth:
    """Load ``configs/robot-truth.yaml`` (or ``path``); raises ConfigError on a bad file."""
    return load(RobotTruth, path or config_path(DEFAULT_TRUTH))
