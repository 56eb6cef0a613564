"""What the executive measured of its robot's drive: ``namo_bt/models/drive_model.json``.

The executive knows of its robot only its spec (``configs/robot.yaml``) and what it measured.
Two figures of a removal's price are not in any spec: how much slower the robot drives with an
MO on its lift, and how much a back-out's duration spreads. ``namo-bench collect --drives
loaded`` measures both on the robot (:mod:`namo_bt.bench.collect_loaded`): paired drives of the
same planned path from the same pose, once carrying an MO and once not, and loaded back-outs
timed against the spec's rest-to-rest reverse time. The file names its source (command, seeds,
n, date), beside the bypass-time model it complements (``bypass_glr.json``). A bad file raises
:class:`ConfigError` naming the file, the field and the value (exit 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from namo_bt.config import ConfigError, from_mapping, spec
from namo_bt.estimators.interval import Interval
from namo_bt.inputs import load_yaml

DEFAULT_DRIVE_MODEL = Path(__file__).resolve().parent.parent / "models" / "drive_model.json"


@dataclass(frozen=True)
class DriveSource:
    """Where the figures come from."""

    command: str = spec("", doc="the command that measured them")
    seeds: list[int] = spec([], doc="the collect seeds (>= 1000, disjoint from the protocol's)")
    n: int = spec(0, lo=0, hi=10**7, doc="paired drives measured")
    date: str = spec("", doc="UTC date of the run")
    commit: str = spec("", doc="the code's commit")


@dataclass(frozen=True)
class DriveModel:
    """The loaded slowdown and the loaded back-out's spread, as measured.

    ``loaded_slowdown``: the median over paired drives of the same path of the loaded duration
    over the unloaded one (> 1: slower);
    the back-out's duration is ``backout_ratio_lo``..``backout_ratio_hi`` times the spec's
    rest-to-rest reverse time (mean -+ 2 sd of the measured ratios, loaded)."""

    loaded_slowdown: float = spec(1.0, lo=0.5, hi=5.0, doc="loaded / unloaded duration of a leg")
    loaded_slowdown_ci: list[float] = spec([], doc="its 95% confidence interval")
    backout_ratio_lo: float = spec(1.0, lo=0.1, hi=10.0, doc="low end of back-out time / spec time")
    backout_ratio_hi: float = spec(1.0, lo=0.1, hi=10.0, doc="high end")
    backout_ratio_mean: float = spec(1.0, lo=0.1, hi=10.0, doc="mean back-out time / spec time")
    mass: float = spec(0.0, lo=0.0, hi=1e4, unit="kg", doc="the carried MO's mass in the collect scenario")
    source: DriveSource = field(default_factory=DriveSource)

    def validate(self, file: str, prefix: str) -> None:
        if self.backout_ratio_lo > self.backout_ratio_hi:
            raise ConfigError(file, f"{prefix}.backout_ratio_lo".lstrip("."), self.backout_ratio_lo,
                              "must be <= backout_ratio_hi")

    def backout(self, reverse_time: float) -> Interval:
        """The loaded back-out's duration [s] for a spec reverse time ``reverse_time`` [s]."""
        return Interval(reverse_time * self.backout_ratio_lo, reverse_time * self.backout_ratio_hi)


def load_drive_model(path: str | Path | None = None) -> DriveModel:
    """The measured drive model (default: the shipped ``namo_bt/models/drive_model.json``)."""
    p = Path(path) if path is not None else DEFAULT_DRIVE_MODEL
    if not p.is_file():
        raise ConfigError(p, "", str(p), "the drive model is missing (run namo-bench collect --drives loaded)")
    return from_mapping(DriveModel, load_yaml(p, "JSON file"), p)  # JSON is YAML: the same bounds
