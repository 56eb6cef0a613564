"""``namo-bench perf``: per-call cost of the executive's hot paths, on this machine.

Each measured thing is a function returning a plain dict that is merged into ``summary.json``.
Sections group them; a section is a function ``fn(trials, seed) -> dict`` registered in
:data:`SECTIONS`. This build has the ``estimators`` section (issue 2) and the ``planner``
section (``planner_query_ms``, issue 4); the decision cycle (``decision_cycle_ms``) and the robot
process (``sim_rtf``, ``step_rtt_ms``) arrive with their issues and register here. Keys that cannot be
measured in a build are absent, never filled with placeholders.

Timings are wall-clock ``time.perf_counter_ns`` per call after a warm-up, reported as the median
(``p50``) and 99th percentile (``p99``) in milliseconds.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = [
    "time_calls",
    "perf_trajectory_blockage",
    "perf_removal_cost_interval",
    "perf_gp_predict",
    "perf_estimators",
    "perf_planner",
    "perf_faults",
    "perf_mission",
    "SECTIONS",
    "TARGETS_MS",
    "machine_info",
    "run_perf",
    "format_table",
]

# per-call targets [ms] on the median, from issue 2's acceptance
TARGETS_MS = {
    "estimators.trajectory_blockage_200_ms": 1.0,
    "estimators.removal_cost_interval_ms": 0.1,
    "estimators.gp_predict_100_ms": 10.0,
    "estimators.gp_predict_100_1thread_ms": 10.0,
    "planner_query_ms": 25.0,  # issue 4
    "decision_cycle_ms": 50.0,  # issue 5 (and <= 4 planner queries: see decision_vs_planner)
    # issue 11: the executive gone after a lost robot process (the tests check only the notice)
    "faults.kill_exit_ms": 3000.0,
    "faults.hang_exit_ms": 4000.0,
}


def time_calls(fn: Callable[[], object], trials: int, warmup: int = 10) -> dict:
    """Call ``fn`` ``warmup`` times untimed, then ``trials`` times timed; ``{p50, p99, min, n}``
    [ms]."""
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    for _ in range(warmup):
        fn()
    ns = np.empty(trials)
    clock = time.perf_counter_ns
    for i in range(trials):
        t0 = clock()
        fn()
        ns[i] = clock() - t0
    ms = ns * 1e-6
    return {
        "p50": float(np.percentile(ms, 50)),
        "p99": float(np.percentile(ms, 99)),
        "min": float(np.min(ms)),  # the uncontended cost when other processes share the CPUs
        "n": int(trials),
    }


def _estimator_params():
    from namo_bt.config import EstimatorConfig, RobotConfig

    return RobotConfig(), EstimatorConfig()


def perf_trajectory_blockage(trials: int = 2000, seed: int = 0, n_waypoints: int = 200) -> dict:
    """``blockage.trajectory_blockage`` on ``n_waypoints`` widths drawn in [0.6, 4] m (aisles to
    open floor), with the configured robot radius, MO size, K and a 300 m² free area."""
    from namo_bt.estimators import blockage

    robot, est = _estimator_params()
    widths = np.random.default_rng(seed).uniform(0.6, 4.0, n_waypoints)
    r, mu, sigma, k = robot.base.radius, est.mo_size.mu, est.mo_size.sigma, est.blockage.k
    return time_calls(lambda: blockage.trajectory_blockage(widths, r, mu, sigma, k, 300.0), trials)


def perf_removal_cost_interval(trials: int = 5000, seed: int = 0) -> dict:
    """``removal.removal_cost_interval`` with interval-valued ``t_mo`` and ``c_bypass``, the
    configured prior Beta counts, ``M`` and confidence."""
    from namo_bt.estimators import removal
    from namo_bt.estimators.interval import Interval

    _, est = _estimator_params()
    t_mo, c_by = Interval(18.0, 26.0), Interval(35.0, 48.0)
    a, b, m, conf = est.prior.alpha, est.prior.beta, est.max_attempts, est.confidence
    return time_calls(lambda: removal.removal_cost_interval(t_mo, a, b, m, c_by, conf), trials)


def synthetic_trajectories(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random polyline paths (2-40 waypoints at 0.25 m, random turns) as features and a
    plausible duration [s]: cruise at 0.5 m/s, 2 s of acceleration per turn burst, 1.2 rad/s of
    turning, 5% noise. Stands in for recorded drives in benchmarks only."""
    from namo_bt.estimators import bypass

    X = np.empty((n, 3))
    y = np.empty(n)
    for i in range(n):
        steps = int(rng.integers(2, 41))
        turns = rng.normal(0.0, rng.uniform(0.0, 0.6), steps - 1)
        heading = np.cumsum(np.concatenate([[rng.uniform(-np.pi, np.pi)], turns]))
        pts = np.cumsum(0.25 * np.column_stack([np.cos(heading), np.sin(heading)]), axis=0)
        X[i] = bypass.trajectory_features(bypass.poses_from_points(pts))
        turning = X[i, 1] * (steps - 1)
        y[i] = (X[i, 0] / 0.5 + 1.0 + turning / 1.2) * (1.0 + 0.05 * rng.standard_normal())
    return X, np.maximum(y, 0.0)


@functools.lru_cache(maxsize=4)
def _fitted_gp(seed: int, n_train: int, n_query: int):
    from namo_bt.estimators import bypass

    X, y = synthetic_trajectories(n_train + n_query, np.random.default_rng(seed))
    t0 = time.perf_counter()
    model = bypass.BypassTimeModel(random_state=seed).fit(X[:n_train], y[:n_train])
    return model, X[n_train:], time.perf_counter() - t0


def perf_gp_predict(trials: int = 300, seed: int = 0, n_train: int = 1500, n_query: int = 100, blas_threads: int | None = None) -> dict:
    """``BypassTimeModel.predict`` of ``n_query`` batched queries with ``n_train`` training
    points of 3 features (fit once, untimed; the fit time is reported as ``fit_s``).

    ``blas_threads`` limits the BLAS thread pool for the timed loop (``threadpoolctl``, the
    scikit-learn dependency); ``None`` leaves the library default (all cores)."""
    model, queries, fit_s = _fitted_gp(seed, n_train, n_query)
    if blas_threads is None:
        out = time_calls(lambda: model.predict(queries), trials)
    else:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(blas_threads, user_api="blas"):
            out = time_calls(lambda: model.predict(queries), trials)
        out["blas_threads"] = blas_threads
    out.update({"n_train": n_train, "n_query": n_query, "fit_s": round(fit_s, 3)})
    return out


def perf_estimators(trials: int | None = None, seed: int = 0, n_train: int = 1500) -> dict:
    """The estimator section: ``{"estimators": {trajectory_blockage_200_ms, removal_cost_interval_ms,
    gp_predict_100_ms, gp_predict_100_1thread_ms}}``, each ``{p50, p99, min, n}`` [ms]."""
    kw = {} if trials is None else {"trials": trials}
    return {
        "estimators": {
            "trajectory_blockage_200_ms": perf_trajectory_blockage(seed=seed, **kw),
            "removal_cost_interval_ms": perf_removal_cost_interval(seed=seed, **kw),
            "gp_predict_100_ms": perf_gp_predict(seed=seed, n_train=n_train, **kw),
            # the same with one BLAS thread: what the executive gets while the robot process
            # keeps the other core busy (OpenBLAS threads spin when the CPUs are oversubscribed)
            "gp_predict_100_1thread_ms": perf_gp_predict(seed=seed, n_train=n_train, blas_threads=1, **kw),
        }
    }


def perf_planner(trials: int | None = None, seed: int = 0) -> dict:
    """The planner section (issue 4): ``{"planner_query_ms": {p50, p99, n, ...}}``, one
    corner-to-corner query on the warehouse grid, from :mod:`namo_bt.bench.perf_planning`."""
    from namo_bt.bench.perf_planning import planner_query_times

    return {"planner_query_ms": planner_query_times(n=50 if trials is None else trials)}


def perf_decision(trials: int | None = None, seed: int = 0) -> dict:
    """The executive section (issue 5): ``{"decision_cycle_ms": {p50, p99, ...}}``, the whole
    estimate-and-decide step at a warehouse blockage (:mod:`namo_bt.bench.perf_decision`), and
    ``decision_cycle_expected_ms`` the same step priced with recourse (``namounc_expected``)."""
    from namo_bt.bench.perf_decision import decision_cycle_times

    n = 30 if trials is None else trials
    return {"decision_cycle_ms": decision_cycle_times(n=n),
            "decision_cycle_expected_ms": decision_cycle_times(n=n, criterion="expected")}


def perf_sim(trials: int | None = None, seed: int = 0) -> dict:
    """The robot-process section (issue 3): lockstep ``sim_rtf`` with lidar 10 Hz and camera
    5 Hz, and the ``sim/step`` round trip ``step_rtt_ms`` (:func:`namo_bt.bench.perf_sim.measure`)."""
    from namo_bt.bench.perf_sim import measure

    result = measure(seconds=60.0 if trials is None else float(trials), seed=seed)
    return {"sim_rtf": result["sim_rtf"], "step_rtt_ms": result["step_rtt_ms"],
            "sim": {k: v for k, v in result.items() if k not in ("sim_rtf", "step_rtt_ms")}}


def perf_faults(trials: int | None = None, seed: int = 0) -> dict:
    """The lost-robot section (issue 11): ``{"faults": {kill_notice_ms, kill_exit_ms,
    hang_notice_ms, hang_exit_ms, lease_ms}}`` from :mod:`namo_bt.bench.perf_faults`, 3 missions
    of each kind by default."""
    from namo_bt.bench.perf_faults import robot_lost_times

    return {"faults": robot_lost_times(trials=3 if trials is None else trials, seed=seed + 1)}


def perf_mission(trials: int | None = None, seed: int = 0, out: str | Path | None = None) -> dict:
    """The end-to-end section (issue 25): ``{"mission": {rtf: {p50, p10, ...}, wall_total_s,
    missions: [...]}}``, the fixed lockstep mission set of :mod:`namo_bt.bench.perf_mission`
    (``trials``: only the first that many missions of it). Run directories go under
    ``out/missions/runs``."""
    import tempfile

    from namo_bt.bench.perf_mission import MISSION_SET, run_mission_set

    missions = MISSION_SET if trials is None else MISSION_SET[:max(1, trials)]
    where = Path(out) / "missions" if out is not None else Path(tempfile.mkdtemp(prefix="namo-perf-mission-"))
    return run_mission_set(where, missions)


def perf_control(trials: int | None = None, seed: int = 0) -> dict:
    """The command-rate section (issue 26): ``{"control": {"controller": {...}, "tree": {...}}}``,
    the gaps between a realtime robot's ``cmd/vel`` messages with the executive's controller and
    without it, over a room mission and inside its decisions (:mod:`namo_bt.bench.perf_control`)."""
    from namo_bt.bench.perf_control import control_intervals

    return control_intervals(trials=trials, seed=seed)


SECTIONS: dict[str, Callable[..., dict]] = {"estimators": perf_estimators, "planner": perf_planner,
                                            "decision": perf_decision, "sim": perf_sim,
                                            "faults": perf_faults, "mission": perf_mission,
                                            "control": perf_control}
#: sections that keep files of their own under ``out`` (their functions take ``out``)
WRITES_FILES = {"mission"}
#: what ``namo-bench perf`` runs without ``--sections``: the mission set (minutes of missions)
#: only when asked for
DEFAULT_SECTIONS = [name for name in SECTIONS if name not in ("mission", "control")]


def machine_info() -> dict:
    """CPU count, platform, Python and the numeric libraries' versions and BLAS threads."""
    import scipy
    import sklearn

    info = {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
    }
    if hasattr(os, "getloadavg"):
        info["load_avg_1min"] = round(os.getloadavg()[0], 2)  # > cpu_count: timings are contended
    try:
        from threadpoolctl import threadpool_info

        info["blas"] = [
            {"api": p.get("internal_api"), "threads": p.get("num_threads")}
            for p in threadpool_info()
            if p.get("user_api") == "blas"
        ]
    except ImportError:  # threadpoolctl is optional (sklearn's dependency, not ours): no "blas" entry
        pass
    return info


def _rows(summary: dict, prefix: str = "") -> list[tuple[str, dict]]:
    rows = []
    for key, value in summary.items():
        if key in ("machine", "sections", "stamp"):
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict) and "p50" in value:
            rows.append((name, value))
        elif isinstance(value, dict):
            rows.extend(_rows(value, f"{name}."))
        elif isinstance(value, (int, float)):
            rows.append((name, {"value": value}))
    return rows


def format_table(summary: dict) -> str:
    """A fixed-width text table of every timing in ``summary`` with its target."""
    lines = [f"{'measure':44s} {'p50 ms':>10s} {'p99 ms':>10s} {'min ms':>10s} {'target':>9s}  ok"]
    for name, v in _rows(summary):
        if "value" in v:
            lines.append(f"{name:44s} {v['value']:>10.4g}")
            continue
        target = TARGETS_MS.get(name)
        ok = "" if target is None else ("yes" if v["p50"] <= target else "NO")
        t = "" if target is None else f"<= {target:g}"
        low = f"{v['min']:>10.4f}" if "min" in v else f"{'':>10s}"
        high = f"{v['p99']:>10.4f}" if "p99" in v else f"{'':>10s}"
        lines.append(f"{name:44s} {v['p50']:>10.4f} {high} {low} {t:>9s}  {ok}")
        if "p10" in v:  # a rate (the mission set's real-time factor): its low tail
            lines.append(f"{name + ' p10':44s} {v['p10']:>10.4f}")
    return "\n".join(lines)


def _ratios(summary: dict) -> None:
    """Derived figures: the decision cycle in planner queries (issue 5: <= 4)."""
    d, p = summary.get("decision_cycle_ms"), summary.get("planner_query_ms")
    if d and p and p.get("p50"):
        summary["decision_vs_planner"] = round(d["p50"] / p["p50"], 2)


def run_perf(out_dir: str | Path, sections: list[str] | None = None, *, trials: int | None = None, seed: int = 0, echo=print) -> dict:
    """Run the ``sections`` (:data:`DEFAULT_SECTIONS` when ``None``), merge their dicts with the machine
    info into ``out_dir/summary.json``, print the table, and return the summary."""
    names = list(DEFAULT_SECTIONS) if sections is None else list(sections)
    unknown = [s for s in names if s not in SECTIONS]
    if unknown:
        raise ValueError(f"unknown perf section(s) {unknown}; known: {sorted(SECTIONS)}")
    summary: dict = {"machine": machine_info(), "sections": names, "stamp": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    for name in names:
        extra = {"out": out_dir} if name in WRITES_FILES else {}
        part = SECTIONS[name](trials=trials, seed=seed, **extra)
        clash = set(part) & set(summary)
        if clash:
            raise RuntimeError(f"perf section {name!r} redefines keys {sorted(clash)}")
        summary.update(part)
    _ratios(summary)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if echo is not None:
        m = summary["machine"]
        load = summary["machine"].get("load_avg_1min")
        busy = f", load average {load:.2f}" if load is not None else ""
        echo(f"namo-bench perf: {m['cpu_count']} CPUs, {m['platform']}, Python {m['python']}{busy}")
        echo(format_table(summary))
        echo(f"wrote {out / 'summary.json'}")
    return summary
