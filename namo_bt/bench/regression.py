"""``namo-bench regression``: the paper's bypass-time regression experiment (section 5.3).

GLR (Gaussian-process regression), the average-speed method and the trapezoid method are fitted
on ``data/bypass_train.csv`` and evaluated on the held-out ``data/bypass_test.csv`` (disjoint
drives, from ``namo-bench collect``). Written to ``--out``: ``summary.json`` (design section 8),
``summary.md`` (our numbers beside the paper's), ``regression_abs_error.png`` (box plot of the
absolute errors, like the paper's figure) and ``regression.csv`` (per test sample).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from namo_bt.bench.collect import read_segments
from namo_bt.estimators import bypass

DATA_DIR = Path(__file__).resolve().parents[2] / "data"
PAPER = {  # median absolute error and IQR [s], paper section 5.3
    "glr": (1.59, 0.69),
    "average_speed": (3.43, 1.35),
    "trapezoid": (3.31, 1.91),
}
LABELS = {"glr": "GLR", "average_speed": "average speed", "trapezoid": "trapezoid"}


def error_stats(errors: np.ndarray) -> dict:
    """Median and interquartile range of absolute errors [s]."""
    q1, med, q3 = np.percentile(errors, [25, 50, 75])
    return {"median_abs_error": float(med), "iqr": float(q3 - q1), "q1": float(q1),
            "q3": float(q3), "mean_abs_error": float(np.mean(errors))}


def run_regression(out: Path, data_dir: Path = DATA_DIR) -> dict:
    """Fit the three models, evaluate them, write the outputs; returns ``summary.json``'s dict."""
    X_train, y_train = read_segments(data_dir / "bypass_train.csv")
    X_test, y_test = read_segments(data_dir / "bypass_test.csv")
    models = {
        "glr": bypass.BypassTimeModel(),
        "average_speed": bypass.AverageSpeedModel(),
        "trapezoid": bypass.TrapezoidModel(),
    }
    errors: dict[str, np.ndarray] = {}
    summary: dict[str, Any] = {"n_train": int(len(y_train)), "n_test": int(len(y_test))}
    predictions = {}
    for name, model in models.items():
        model.fit(X_train, y_train)
        mean, std = model.predict(X_test)
        predictions[name] = (mean, std)
        errors[name] = np.abs(mean - y_test)
        summary[name] = error_stats(errors[name])
    mean, std = predictions["glr"]
    inside = np.abs(y_test - mean) <= 2.0 * std
    summary["glr"]["interval_coverage"] = float(inside.mean())
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    _write_table(out / "summary.md", summary)
    _write_rows(out / "regression.csv", X_test, y_test, predictions)
    _plot(out / "regression_abs_error.png", errors)
    return summary


def _write_table(path: Path, summary: dict) -> None:
    lines = [
        "# Bypass-time regression (paper section 5.3)",
        "",
        f"Training drives: {summary['n_train']}, test drives: {summary['n_test']} "
        "(disjoint seeds, each from standstill to standstill). Absolute error of the predicted "
        "duration [s]. Command: `namo-bench regression`.",
        "",
        "| method | median abs. error (ours) | median (paper) | IQR (ours) | IQR (paper) |",
        "|---|---|---|---|---|",
    ]
    for name, (p_med, p_iqr) in PAPER.items():
        s = summary[name]
        lines.append(f"| {LABELS[name]} | {s['median_abs_error']:.2f} s | {p_med:.2f} s | "
                     f"{s['iqr']:.2f} s | {p_iqr:.2f} s |")
    lines += ["", f"GLR ±2σ interval coverage on the test set: "
                  f"{100 * summary['glr']['interval_coverage']:.1f}% (nominal 95.4%)."]
    path.write_text("\n".join(lines) + "\n")


def _write_rows(path: Path, X: np.ndarray, y: np.ndarray, predictions: dict) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["F_l", "F_s", "F_v", "duration"] + [f"{n}_{k}" for n in predictions
                                                         for k in ("mean", "std")])
        for i in range(len(y)):
            w.writerow([f"{v:.4f}" for v in (*X[i], y[i])]
                       + [f"{predictions[n][k][i]:.4f}" for n in predictions for k in (0, 1)])


def _plot(path: Path, errors: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    names = list(errors)
    ax.boxplot([errors[n] for n in names], notch=True, showfliers=True,
               tick_labels=[LABELS[n] for n in names])
    ax.set_ylabel("absolute error of predicted bypass time [s]")
    ax.set_title("Bypass-time prediction on held-out drives")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
