"""``namo-bench legs``: how the GLR-priced legs really run on this robot, measured on its missions.

Every decision in a ``report.json`` lists the legs executed after it with their predicted
interval ``[T - 2σ, T + 2σ]`` and the actual robot time (:class:`namo_bt.observe.recording.ReportBuilder`).
For each kind of leg (``approach``, ``carry``, ``after``, ``bypass``) this fits::

    actual ≈ scale · T + ε,   ε ~ N(0, (scale σ)² + extra_sd²)

with ``scale = Σ actual / Σ T`` (the ratio estimator) and ``extra_sd`` the residual spread the
GLR's σ does not explain (0 when it explains all of it). Legs cut short (a blockage, a failed
leg) are left out: the blockage recourse prices those. The result is the ``expected`` section of
``estimators.yaml`` that strategy ``namounc_expected`` prices with; fit it on development seeds
(>= 1000), never on the seeds it is evaluated on.

Writes into ``--out``: ``legs.json`` (the fit per kind and the missions it came from), ``legs.md``
(a table), ``estimators.yaml`` (the given one with the fitted ``expected`` section) and
``legs.png`` (actual against predicted, per kind).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

KINDS = ("approach", "carry", "after", "bypass")


def leg_samples(reports: list[dict]) -> dict[str, list[tuple[float, float, float]]]:
    """``{kind: [(T, σ, actual)]}`` [s] from the reports' decisions (legs that ran to their end)."""
    out: dict[str, list[tuple[float, float, float]]] = {k: [] for k in KINDS}
    for r in reports:
        for d in r.get("decisions", []):
            previous: dict = {}
            for leg in d.get("legs", []):
                name, pred = leg.get("name"), leg.get("predicted")
                # an approach after a failed load is the robot still at its stand: priced as 0 s
                retry = name == "approach" and previous.get("name") == "load" and previous.get("ok") is False
                previous = leg
                if (name not in out or pred is None or leg.get("ok") is False or leg.get("actual") is None
                        or retry):
                    continue
                lo, hi = float(pred[0]), float(pred[1])
                if not (math.isfinite(lo) and math.isfinite(hi)):
                    continue
                out[name].append((0.5 * (lo + hi), 0.25 * (hi - lo), float(leg["actual"])))
    return out


def fit_leg(samples: list[tuple[float, float, float]]) -> dict:
    """``{n, scale, extra_sd, predicted_mean, actual_mean, residual_sd}`` of one kind (scale 1,
    extra_sd 0 without samples)."""
    if not samples:
        return {"n": 0, "scale": 1.0, "extra_sd": 0.0}
    a = np.asarray(samples, dtype=float)
    t, sd, actual = a[:, 0], a[:, 1], a[:, 2]
    scale = float(actual.sum() / t.sum()) if t.sum() > 0 else 1.0
    resid = actual - scale * t
    extra = float(np.sqrt(max(np.mean(resid ** 2) - np.mean((scale * sd) ** 2), 0.0)))
    return {"n": int(len(a)), "scale": round(scale, 4), "extra_sd": round(extra, 4),
            "predicted_mean": round(float(t.mean()), 3), "actual_mean": round(float(actual.mean()), 3),
            "residual_sd": round(float(resid.std()), 3)}


def read_reports(folders: list[Path]) -> list[dict]:
    """Every ``runs/*/report.json`` (or ``*/report.json``) under the folders."""
    reports = []
    for folder in folders:
        for path in sorted(set(folder.glob("runs/*/report.json")) | set(folder.glob("*/report.json"))):
            reports.append(json.loads(path.read_text()))
    return reports


def run_legs(folders: list[Path], out: Path, estimator_config: str | None = None) -> dict:
    """Fit every kind on the missions under ``folders`` and write the outputs (module docstring)."""
    import yaml

    from namo_bt.config import config_path, load_estimator_config

    reports = read_reports(folders)
    if not reports:
        raise SystemExit(f"namo-bench legs: no runs/*/report.json under {[str(f) for f in folders]}")
    seeds = sorted({int(r["seed"]) for r in reports if "seed" in r})
    samples = leg_samples(reports)
    fits = {kind: fit_leg(samples[kind]) for kind in KINDS}
    out.mkdir(parents=True, exist_ok=True)
    sources = [str(f) for f in folders]
    summary = {"missions": len(reports), "seeds": [seeds[0], seeds[-1]] if seeds else [],
               "from": sources, "legs": fits}
    (out / "legs.json").write_text(json.dumps(summary, indent=2) + "\n")
    lines = ["| leg | n | predicted mean [s] | actual mean [s] | scale | extra σ [s] |", "|---|---|---|---|---|---|"]
    for kind, f in fits.items():
        lines.append(f"| {kind} | {f['n']} | {f.get('predicted_mean', '–')} | {f.get('actual_mean', '–')} | "
                     f"{f['scale']} | {f['extra_sd']} |")
    (out / "legs.md").write_text(f"Legs of {len(reports)} missions, seeds {summary['seeds']}, from "
                                 f"{', '.join(sources)}.\n\n" + "\n".join(lines) + "\n")
    source = Path(estimator_config) if estimator_config else config_path("estimators.yaml")
    load_estimator_config(source)  # a bad file is named before anything is written from it
    raw = yaml.safe_load(source.read_text()) or {}
    raw["expected"] = {kind: {"scale": f["scale"], "extra_sd": f["extra_sd"]} for kind, f in fits.items()}
    (out / "estimators.yaml").write_text(
        f"# {source.name} with the legs measured by namo-bench legs on seeds {summary['seeds']}\n"
        + yaml.safe_dump(raw, sort_keys=False))
    _plot(samples, fits, out / "legs.png")
    return summary


def _plot(samples: dict, fits: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(KINDS), figsize=(4 * len(KINDS), 4))
    for ax, kind in zip(axes, KINDS, strict=True):
        a = np.asarray(samples[kind], dtype=float).reshape(-1, 3)
        top = max(float(a[:, [0, 2]].max()) if len(a) else 1.0, 1.0) * 1.05
        ax.plot([0, top], [0, top], color="0.6", lw=1, label="actual = predicted")
        ax.plot([0, top], [0, top * fits[kind]["scale"]], color="C1", lw=1.5,
                label=f"fit: scale {fits[kind]['scale']:.2f}")
        if len(a):
            ax.errorbar(a[:, 0], a[:, 2], xerr=2 * a[:, 1], fmt="o", ms=3, alpha=0.6, color="C0",
                        elinewidth=0.6, label="legs (±2σ predicted)")
        ax.set(title=f"{kind} (n = {len(a)})", xlabel="predicted T [s]", ylabel="actual [s]",
               xlim=(0, top), ylim=(0, top))
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
