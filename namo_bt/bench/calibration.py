"""``namo-bench calibration``: does each interval meet what its option really costs?

For every draw (a warehouse configuration and a seed), a strategy (``--strategy``, NAMOUnc by
default) runs to its first decision and on; then every other option of that decision is
executed in turn from the same seeded state
(lockstep, the choice forced with ``MissionOptions.forced``), so that each option's interval
meets the cost its option realised: the robot time from the decision to the goal [s] (the
mission time limit when the goal is not reached). The draw's first decision also tells whether
the blocking MO's 95% belief region held its true centre.

``results.csv`` has a row per executed option; ``summary.json`` has

- ``belief_coverage``: share of decisions whose 95% region of the blocking MO holds its true centre,
- ``interval_coverage``: share of executed options whose realised cost lies in its interval,
- ``n_options``: executed options, ``n_decisions``: draws with a decision,
- ``chose_fastest``: share of decisions whose choice was the fastest executed option,
- ``mean_regret_s``: mean of (chosen minus fastest) realised cost [s],
- ``interval_coverage_unblocked``, ``n_unblocked``: the options whose run met no further
  blockage (no later decision), against their interval without its blockage term
  (``[lo - blocked.lo, hi - blocked.hi]``). An option's interval adds the *expected* cost of
  unseen MOs on its way (paper eq. 7), p(b|T) times a removal: a run either meets one (and costs
  far more) or not (and costs less), so the full interval is not a prediction interval for a
  single run; without the term it is, for the runs that met none.

- ``hindsight_s``: per draw, the realised cost of its fastest executed option (the best that any
  choice at that decision could have done, a lower bound on it), in ``hindsight.csv``.

Later decisions (after the forced first one) follow the strategy's own rule. Scenarios are names
or scenario files (``--scenarios a,b|FILE.yaml``). Each draw is kept in
``draws/<scenario>-<seed>.json`` as soon as it is done, so an interrupted run resumes where it
stopped.
"""

from __future__ import annotations

import csv
import json
import math
import multiprocessing
import time
from pathlib import Path

import numpy as np

from namo_bt.bench.coverage import belief_holds_truth
from namo_bt.bench.worker import limit_malloc_arenas

FIELDS = ["experiment", "scenario", "seed", "trial", "option", "lo", "hi", "realised", "covered",
          "chosen", "success", "decision_t", "blocked_lo", "blocked_hi", "later_decisions"]


def _events(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]


def realised_cost(events: list[dict], time_limit: float) -> tuple[float, bool] | None:
    """Robot time [s] from the first decision to the goal (to the time limit when the goal was
    not reached) and whether it was reached; None without a decision."""
    decision = next((e for e in events if e["event"] == "decision"), None)
    end = next((e for e in events if e["event"] == "mission_end"), None)
    if decision is None or end is None:
        return None
    start = next(e for e in events if e["event"] == "mission_start")["t"]
    if end["success"]:
        return end["t"] - decision["t"], True
    return start + time_limit - decision["t"], False


def _first_decision(events: list[dict]) -> dict | None:
    return next((e for e in events if e["event"] == "decision"), None)


def blockage_term(events: list[dict], option: str) -> tuple[float, float]:
    """The option's expected blockage cost [lo, hi] [s] at the first estimate ((0, 0) if none)."""
    estimate = next((e for e in events if e["event"] == "estimate"), None)
    blocked = ((estimate or {}).get("options", {}).get(option) or {}).get("blocked") or [0.0, 0.0]
    return _num(blocked[0]), _num(blocked[1])


def scenario_key(scenario: str) -> str:
    """The name a draw's files carry: the scenario name, or a scenario file's stem."""
    return Path(scenario).stem if scenario.endswith((".yaml", ".yml")) else scenario


def run_draw(scenario: str, seed: int, trial: int, out: Path, endpoint: str,
             estimator_config: str | None = None, strategy: str = "namounc") -> dict:
    """One draw: ``strategy``, then every other option of its first decision forced."""
    from namo_bt.mission import MissionOptions, run_mission

    def mission(forced: dict | None, name: str):
        run_dir = out / "runs" / f"{scenario_key(scenario)}-{seed}-{name}"
        result = run_mission(MissionOptions(scenario=scenario, strategy=strategy, seed=seed, out=run_dir,
                                            connect=endpoint, reset=True, quiet=True, forced=forced,
                                            estimator_config=estimator_config))
        return result.report, _events(run_dir)

    report, events = mission(None, strategy)
    limit = 300.0
    executed: list[dict] = []
    draw: dict = {"scenario": scenario_key(scenario), "seed": seed, "trial": trial, "options": executed,
                  "belief_holds": None, "strategy": strategy}
    decision = _first_decision(events)
    if decision is None:
        return draw
    draw["belief_holds"] = belief_holds_truth(events, report)
    chosen = decision["choice"]
    runs = {chosen: events}
    for option, (lo, hi) in decision["options"].items():
        if option == chosen or not (math.isfinite(_num(lo)) and math.isfinite(_num(hi))):
            continue
        runs[option] = mission({0: option}, option.replace(":", "-"))[1]
    for option, evs in runs.items():
        cost = realised_cost(evs, limit)
        forced_decision = _first_decision(evs)
        lo, hi = (_num(v) for v in decision["options"][option])
        if cost is None or forced_decision is None:
            continue
        # the same seeded state: the forced run met the same options
        same = forced_decision["options"] == decision["options"]
        b_lo, b_hi = blockage_term(events, option)
        later = sum(1 for e in evs if e["event"] == "decision") - 1
        executed.append({"option": option, "lo": lo, "hi": hi, "realised": round(cost[0], 3),
                         "success": cost[1], "chosen": option == chosen, "same_state": same,
                         "decision_t": decision["t"], "blocked": [b_lo, b_hi], "later_decisions": later})
    return draw


def _num(v) -> float:
    return float("inf") if v == "inf" else float(v)


def _run_chunk(args: tuple[list[tuple[str, int, int]], str, str | None, str]) -> None:
    """A worker: one robot process, its draws one after another."""
    from namo_bt.robot_process import start_robot_process

    draws, out_dir, estimator_config, strategy = args
    out = Path(out_dir)
    (out / "draws").mkdir(parents=True, exist_ok=True)
    with start_robot_process(draws[0][0], draws[0][1], log_dir=out / "logs") as robot:
        for scenario, seed, trial in draws:
            draw = run_draw(scenario, seed, trial, out, robot.endpoint, estimator_config, strategy)
            path = out / "draws" / f"{scenario_key(scenario)}-{seed}.json"
            path.write_text(json.dumps(draw, indent=1) + "\n")
            n = len(draw["options"])
            print(f"  calibration {scenario} seed {seed}: {n} options executed", flush=True)


def summarise(draws: list[dict]) -> dict:
    """The ``summary.json`` figures of a list of draws (see the module docstring)."""
    options = [o for d in draws for o in d["options"]]
    covered = [o["lo"] <= o["realised"] <= o["hi"] for o in options]
    unblocked = [o["lo"] - o["blocked"][0] <= o["realised"] <= o["hi"] - o["blocked"][1]
                 for o in options if "blocked" in o and o.get("later_decisions", 1) == 0]
    beliefs = [d["belief_holds"] for d in draws if d["belief_holds"] is not None]
    fastest, regret = [], []
    for d in draws:
        if len(d["options"]) < 2:
            continue
        best = fastest_option(d)["realised"]
        chosen = [o["realised"] for o in d["options"] if o["chosen"]]
        if chosen:
            fastest.append(chosen[0] <= best + 1e-9)
            regret.append(chosen[0] - best)
    return {"belief_coverage": _share(beliefs), "interval_coverage": _share(covered),
            "n_options": len(options), "n_decisions": sum(1 for d in draws if d["options"]),
            "n_compared": len(fastest), "chose_fastest": _share(fastest),
            "mean_regret_s": round(float(np.mean(regret)), 3) if regret else None,
            "interval_coverage_unblocked": _share(unblocked), "n_unblocked": len(unblocked),
            "same_state": _share([o["same_state"] for o in options]),
            "hindsight_s": (round(float(np.mean([fastest_option(d)["realised"] for d in draws if d["options"]])), 3)
                            if any(d["options"] for d in draws) else None),
            **observable_best(draws)}


def observable_best(draws: list[dict]) -> dict:
    """What the best rule that sees only what the robot saw could reach: draws whose first
    decision had the same seed and the same options with the same intervals (the same world
    model: configurations that differ only where the robot has not looked yet) must get the same
    choice, so per such group the one option of least total realised cost is taken.

    ``observable_chose_fastest`` and ``observable_regret_s`` are that rule's figures, the bounds
    of ``chose_fastest`` and ``mean_regret_s`` for any executive with partial knowledge;
    ``n_groups`` the groups."""
    groups: dict[tuple, list[dict]] = {}
    for d in draws:
        if len(d["options"]) < 2:
            continue
        key = (d.get("seed"), tuple(sorted((o["option"], round(float(o["lo"]), 3), round(float(o["hi"]), 3))
                                           for o in d["options"])))
        groups.setdefault(key, []).append(d)
    fastest, regret = [], []
    for members in groups.values():
        names = set.intersection(*({o["option"] for o in d["options"]} for d in members))
        cost = {n: sum(next(o["realised"] for o in d["options"] if o["option"] == n) for d in members)
                for n in names}
        pick = min(sorted(cost), key=lambda n: cost[n])
        for d in members:
            best = fastest_option(d)["realised"]
            mine = next(o["realised"] for o in d["options"] if o["option"] == pick)
            fastest.append(mine <= best + 1e-9)
            regret.append(mine - best)
    return {"observable_chose_fastest": _share(fastest),
            "observable_regret_s": round(float(np.mean(regret)), 3) if regret else None,
            "n_groups": len(groups)}


def fastest_option(draw: dict) -> dict:
    """The draw's executed option of least realised cost: the hindsight reference at its first
    decision (``realised``: robot time from the decision to the goal [s])."""
    return min(draw["options"], key=lambda o: o["realised"])


def hindsight(draws: list[dict]) -> dict[tuple[str, int], float]:
    """``{(scenario, seed): realised cost of the draw's fastest executed option [s]}``."""
    return {(d["scenario"], int(d["seed"])): fastest_option(d)["realised"] for d in draws if d["options"]}


def _share(flags: list[bool]) -> float | None:
    return round(sum(flags) / len(flags), 4) if flags else None


def write_results(out: Path, draws: list[dict]) -> dict:
    """``results.csv`` (a row per executed option) and ``summary.json``."""
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for d in draws:
            for o in d["options"]:
                w.writerow({"experiment": "calibration", "scenario": d["scenario"], "seed": d["seed"],
                            "trial": d["trial"], "option": o["option"], "lo": o["lo"], "hi": o["hi"],
                            "realised": o["realised"], "covered": int(o["lo"] <= o["realised"] <= o["hi"]),
                            "chosen": int(o["chosen"]), "success": int(o["success"]),
                            "decision_t": o["decision_t"], "blocked_lo": o.get("blocked", [None])[0],
                            "blocked_hi": o.get("blocked", [None, None])[1],
                            "later_decisions": o.get("later_decisions")})
    with open(out / "hindsight.csv", "w", newline="") as f:
        rows = csv.writer(f)
        rows.writerow(["scenario", "seed", "decision_t", "hindsight_cost", "best_option"])
        for d in draws:
            if d["options"]:
                best = fastest_option(d)
                rows.writerow([d["scenario"], d["seed"], best["decision_t"], best["realised"], best["option"]])
    summary = summarise(draws)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def run_calibration(out: Path, trials: int, workers: int, scenarios: list[str], seed: int = 0,
                    estimator_config: str | None = None, strategy: str = "namounc") -> dict:
    """Run the draws of ``scenarios`` (names or files) not yet in ``out/draws``, then write
    the results; ``estimator_config`` is
    every mission's ``estimators.yaml`` (e.g. the fusion of independent sightings), ``strategy``
    the one whose first decision is calibrated."""
    out.mkdir(parents=True, exist_ok=True)
    todo = [(sc, seed + t, t) for sc in scenarios for t in range(trials)
            if not (out / "draws" / f"{scenario_key(sc)}-{seed + t}.json").exists()]
    for path in sorted((out / "draws").glob("*.json")):
        done = json.loads(path.read_text()).get("strategy", "namounc")
        if done != strategy:
            raise SystemExit(f"namo-bench calibration: {path} is a draw of strategy {done}, not {strategy}: "
                             "resume it with --strategy " + done + ", or start a new --out")
    started = time.monotonic()
    print(f"namo-bench calibration: {len(todo)} draws of {strategy} to run, {workers} workers", flush=True)
    if todo:
        chunks = [todo[i::workers] for i in range(workers) if todo[i::workers]]
        ctx = multiprocessing.get_context("spawn")
        with ctx.Pool(len(chunks), initializer=limit_malloc_arenas) as pool:
            pool.map(_run_chunk, [(c, str(out), estimator_config, strategy) for c in chunks])
    draws = [json.loads(p.read_text()) for p in sorted((out / "draws").glob("*.json"))]
    summary = write_results(out, draws)
    print(f"namo-bench calibration: {len(draws)} draws in {(time.monotonic() - started) / 60:.1f} min: "
          f"{json.dumps(summary)}", flush=True)
    return summary
