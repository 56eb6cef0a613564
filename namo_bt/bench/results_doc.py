"""``docs/results.md``: the paper's tables and figures from one ``results.csv`` (``namo-bench all``).

The generated part sits between two markers and is rewritten on every run; the text around it
(the discussion) is kept. Every mean comes with its 95% confidence interval (Student t), and
every claimed improvement with a paired test: the strategies of one cell run the same seeds,
so the same start, goal and MO draws, and the difference per seed is what is tested (paired
t-test on the differences; their 95% CI is given too). Failures count as 300 s, as in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

BEGIN = "<!-- namo-bench all: generated from here -->"
END = "<!-- namo-bench all: generated up to here -->"

HINDSIGHT = "hindsight"  # per draw, the best option executed at its first decision
W_ACTION, WO_ACTION = "namounc", "namounc_no_action_unc"
W_BLOCK, WO_BLOCK = "namounc", "namounc_no_blockage_unc"
CONFIGS = ["ABC", "AB", "BC", "ABE", "ABD", "BCE"]
#: configurations beside the paper's six, not pooled with them: every way to the goal blocked
ALL_BLOCKED = ["ABDE"]
STRATEGIES = ["namounc", "priority_bypass", "priority_removal", "random_choice",
              "namounc_no_action_unc", "namounc_no_blockage_unc", "informed",
              "namounc_expected", "namounc_expected_no_action_unc", "namounc_expected_no_blockage_unc", "lamb"]
SHORT = {"namounc": "NAMOUnc", "priority_bypass": "prio. bypass", "priority_removal": "prio. removal",
         "random_choice": "random", "namounc_no_action_unc": "w/o action unc.",
         "namounc_no_blockage_unc": "w/o blockage unc.", "informed": "informed",
         "namounc_expected": "NAMOUnc-E", "namounc_expected_no_action_unc": "E w/o action unc.",
         "namounc_expected_no_blockage_unc": "E w/o blockage unc.", "lamb": "LaMB", HINDSIGHT: "hindsight"}
#: the calibration folders (under results/) whose executed options make the hindsight reference
CALIBRATIONS = ["calibration", "calibration-expected"]

#: the paper's numbers [s]: (experiment, key) -> text
PAPER_BLOCKAGE = {("AB", "w/o"): "67.04 ± 2.54", ("AB", "w/"): "77.77 ± 2.63",
                  ("ABE", "w/o"): "141.02 ± 16.81", ("ABE", "w/"): "90.08 ± 2.25",
                  ("overall", "w/o"): "104.03", ("overall", "w/"): "83.92"}
PAPER_ACTION_IQR = {("0.9", "w/"): 2.53, ("0.2", "w/"): 1.35, ("0.9", "w/o"): 6.16, ("0.2", "w/o"): 34.14}
PAPER_SR_BIAS = {("0.9", "0.9"): ("68.99 ± 4.42", "93.80 ± 4.53"), ("0.5", "0.5"): ("98.31 ± 21.81", "94.19 ± 12.86"),
                 ("0.2", "0.2"): ("164.15 ± 80.89", "85.14 ± 1.92"),
                 ("0.9", "0.2"): ("164.15 ± 80.89", "168.19 ± 39.50"), ("0.9", "0.5"): ("98.31 ± 21.81", "109.24 ± 15.91"),
                 ("0.5", "0.2"): ("164.15 ± 80.89", "113.46 ± 22.17"), ("0.5", "0.9"): ("68.99 ± 4.42", "91.03 ± 6.95"),
                 ("0.2", "0.5"): ("98.31 ± 21.81", "85.57 ± 2.31"), ("0.2", "0.9"): ("68.99 ± 4.42", "84.45 ± 2.42"),
                 ("unbiased", "overall"): ("110.48", "91.04"), ("biased", "overall"): ("110.48", "108.66")}
PAPER_ROOM = {"namounc": "79.56", "priority_removal": "77.68", "priority_bypass": "300 (always fails)"}


# ---------------------------------------------------------------------- statistics


def times(rows: list[dict], experiment: str, scenario: str, strategy: str) -> dict[int, float]:
    """seed -> mission time [s] (failures at 300 s) of one cell."""
    return {int(r["seed"]): float(r["mission_time"]) for r in rows
            if r["experiment"] == experiment and r["scenario"] == scenario and r["strategy"] == strategy}


def ci95(x) -> float:
    """Half-width of the 95% confidence interval of the mean [same unit as x] (nan for n < 2)."""
    from scipy.stats import t

    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return float("nan")
    return float(t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))


def iqr(x) -> float:
    """Interquartile range [same unit as x]."""
    q1, q3 = np.percentile(np.asarray(x, dtype=float), [25, 75])
    return float(q3 - q1)


def paired(a: Mapping[Any, float], b: Mapping[Any, float]) -> tuple[float, float, float, int]:
    """(mean of a − b, its 95% CI half-width, two-sided paired t-test p, n) over common keys
    (seeds, or ``(setup, seed)`` pairs)."""
    from scipy.stats import ttest_rel

    seeds = sorted(set(a) & set(b))
    d = np.array([a[s] - b[s] for s in seeds])
    if len(d) < 2:
        return float("nan"), float("nan"), float("nan"), len(d)
    p = 1.0 if np.allclose(d, d[0]) and abs(d[0]) < 1e-12 else float(ttest_rel([a[s] for s in seeds],
                                                                                 [b[s] for s in seeds]).pvalue)
    return float(d.mean()), ci95(d), p, len(d)


def spread_test(a: dict, b: dict) -> tuple[float, float]:
    """Brown–Forsythe p of equal spread of the values of ``a`` and ``b`` (keys ``(setup, seed)``):
    pooled, and within setups (each value less its setup's median, so that the setups' own
    differences do not count as spread)."""
    from scipy.stats import levene

    def within(d):
        out = []
        for setup in {k[0] for k in d}:
            v = np.array([t for k, t in d.items() if k[0] == setup])
            out += list(v - np.median(v))
        return out

    va, vb = list(a.values()), list(b.values())
    if len(va) < 2 or len(vb) < 2 or (np.ptp(va) == 0 and np.ptp(vb) == 0):
        return float("nan"), float("nan")
    return float(levene(va, vb, center="median").pvalue), float(levene(within(a), within(b), center="median").pvalue)


def fmt_mean(x) -> str:
    x = np.asarray(list(x), dtype=float)
    if len(x) == 0:
        return "–"
    return f"{x.mean():.1f} ± {x.std(ddof=1) if len(x) > 1 else 0.0:.1f}"


def fmt_diff(d: tuple[float, float, float, int]) -> str:
    mean, half, p, n = d
    if not math.isfinite(mean):
        return "–"
    return f"{mean:+.1f} [{mean - half:+.1f}, {mean + half:+.1f}]" + (f", p = {p:.2g}" if math.isfinite(p) else "")


# ---------------------------------------------------------------------- sections


def blockage_section(rows: list[dict], img: Path) -> list[str]:
    out = ["### Blockage uncertainty (paper Table III)", "",
           "Mean ± std [s]; w/ − w/o is the paired difference with its 95% CI and paired t-test p.", "",
           "| env | w/o (ours) | w/ (ours) | w/ − w/o | w/o (paper) | w/ (paper) |", "|---|---|---|---|---|---|"]
    both: dict[str, list[float]] = {"w/": [], "w/o": []}
    panels = {}
    for env in ("AB", "ABE"):
        sc = f"warehouse-{env}"
        w, wo = times(rows, "blockage", sc, W_BLOCK), times(rows, "blockage", sc, WO_BLOCK)
        if not w and not wo:
            continue
        both["w/"] += list(w.values())
        both["w/o"] += list(wo.values())
        panels[env] = {"w/o": list(wo.values()), "w/": list(w.values())}
        out.append(f"| {env} | {fmt_mean(wo.values())} | {fmt_mean(w.values())} | {fmt_diff(paired(w, wo))} | "
                   f"{PAPER_BLOCKAGE[(env, 'w/o')]} | {PAPER_BLOCKAGE[(env, 'w/')]} |")
    if not panels:
        return []
    if panels:
        out.append(f"| overall | {np.mean(both['w/o']):.1f} | {np.mean(both['w/']):.1f} | | "
                   f"{PAPER_BLOCKAGE[('overall', 'w/o')]} | {PAPER_BLOCKAGE[('overall', 'w/')]} |")
        boxes(img / "blockage.png", "Blockage uncertainty", panels)
        out += ["", f"![blockage](results/{(img / 'blockage.png').name})"]
    return out + [""]


def action_section(rows: list[dict], img: Path) -> list[str]:
    out = ["### Action uncertainty (paper Fig. 5)", "",
           "Mean ± std and IQR [s] per setup; w/ − w/o paired, with its 95% CI and p. The last row of "
           "each SR pools the three setups, as the paper's IQRs do.", "",
           "| SR | env | w/ | IQR w/ | w/o | IQR w/o | w/ − w/o |", "|---|---|---|---|---|---|---|"]
    panels, spread = {}, {}
    for sr, label in (("0.9", "easy"), ("0.2", "hard")):
        pool_w, pool_wo = {}, {}
        for env in ("ABC", "AB", "BC"):
            sc = f"warehouse-{env}-sr{sr}"
            w, wo = times(rows, "action", sc, W_ACTION), times(rows, "action", sc, WO_ACTION)
            if not w and not wo:
                continue
            pool_w.update({(env, s): t for s, t in w.items()})
            pool_wo.update({(env, s): t for s, t in wo.items()})
            panels[f"{env} SR {sr}"] = {"w/": list(w.values()), "w/o": list(wo.values())}
            out.append(f"| {sr} ({label}) | {env} | {fmt_mean(w.values())} | {iqr(list(w.values())):.2f} | "
                       f"{fmt_mean(wo.values())} | {iqr(list(wo.values())):.2f} | {fmt_diff(paired(w, wo))} |")
        if pool_w:
            out.append(f"| {sr} ({label}) | **pooled** | {fmt_mean(pool_w.values())} | "
                       f"**{iqr(list(pool_w.values())):.2f}** (paper {PAPER_ACTION_IQR[(sr, 'w/')]}) | "
                       f"{fmt_mean(pool_wo.values())} | **{iqr(list(pool_wo.values())):.2f}** "
                       f"(paper {PAPER_ACTION_IQR[(sr, 'w/o')]}) | {fmt_diff(paired(pool_w, pool_wo))} |")
            spread[sr] = spread_test(pool_w, pool_wo)
    for sr, (p_all, p_within) in spread.items():
        out.append(f"\nSR {sr}: equal spread of w/ and w/o (Brown–Forsythe test), pooled p = {p_all:.2g}; "
                   f"within setups (each run's deviation from its setup's median) p = {p_within:.2g}.")
    if not panels:
        return []
    boxes(img / "action.png", "Action uncertainty: easy MOs (top), hard MOs (bottom)", panels, cols=3)
    return out + ["", "![action](results/action.png)", ""]


def sr_bias_section(rows: list[dict]) -> list[str]:
    out = ["### Bias between estimated and real SR, warehouse-ABC (paper Table II)", "",
           "Mean ± std [s]; w/ − w/o paired, 95% CI and p.", "",
           "| | estimated SR | real SR | w/o (ours) | w/ (ours) | w/ − w/o | w/o (paper) | w/ (paper) |",
           "|---|---|---|---|---|---|---|---|"]
    groups: dict[str, tuple[list[float], list[float]]] = {"unbiased": ([], []), "biased": ([], [])}
    order = [("0.9", "0.9"), ("0.5", "0.5"), ("0.2", "0.2"),  # the paper's rows
             ("0.9", "0.2"), ("0.9", "0.5"), ("0.5", "0.2"), ("0.5", "0.9"), ("0.2", "0.5"), ("0.2", "0.9")]
    for e, r in order:
        kind = "unbiased" if e == r else "biased"
        sc = f"warehouse-ABC-sr{r}" if e == r else f"warehouse-ABC-est{e}-sr{r}"
        w, wo = times(rows, "sr-bias", sc, W_ACTION), times(rows, "sr-bias", sc, WO_ACTION)
        if not w and not wo:
            continue
        groups[kind][0].extend(wo.values())
        groups[kind][1].extend(w.values())
        pw, pwo = PAPER_SR_BIAS[(e, r)][1], PAPER_SR_BIAS[(e, r)][0]
        out.append(f"| {kind} | {e} | {r} | {fmt_mean(wo.values())} | {fmt_mean(w.values())} | "
                   f"{fmt_diff(paired(w, wo))} | {pwo} | {pw} |")
    if not groups["unbiased"][1] and not groups["biased"][1]:
        return []
    for kind, (wo_all, w_all) in groups.items():
        if w_all:
            p_wo, p_w = PAPER_SR_BIAS[(kind, "overall")]
            out.append(f"| {kind} | overall | | {np.mean(wo_all):.1f} | {np.mean(w_all):.1f} | | {p_wo} | {p_w} |")
    return out + [""]


def hindsight_rows(rows: list[dict], results: Path | None) -> list[dict]:
    """Overall rows of the hindsight reference: per warehouse draw, the mission time had the first
    decision taken the option that turned out fastest (its time to the decision plus the least
    realised cost of any option executed there, over every calibration run in ``CALIBRATIONS``);
    a draw with no decision takes NAMOUnc's time (every strategy drives the same way there)."""
    import json

    from namo_bt.bench.calibration import fastest_option

    if results is None:
        return []
    best: dict[tuple[str, int], float] = {}
    seen: set[tuple[str, int]] = set()
    for name in CALIBRATIONS:
        for f in sorted((results / name / "draws").glob("*.json")):
            d = json.loads(f.read_text())
            key = (d["scenario"], int(d["seed"]))
            seen.add(key)
            if d["options"]:
                o = fastest_option(d)
                best[key] = min(best.get(key, math.inf), float(o["decision_t"]) + float(o["realised"]))
    out = []
    for r in rows:
        key = (r["scenario"], int(r["seed"]))
        if r["experiment"] != "overall" or r["strategy"] != "namounc" or key not in seen:
            continue
        t = best.get(key, float(r["mission_time"]))
        out.append({"experiment": "overall", "scenario": r["scenario"], "strategy": HINDSIGHT,
                    "seed": r["seed"], "mission_time": min(t, float(r["mission_time"])),
                    "success": int(t < 300.0)})
    return out


def overall_section(rows: list[dict], img: Path, results: Path | None = None) -> list[str]:
    rows = rows + hindsight_rows(rows, results)
    strategies = [s for s in STRATEGIES + [HINDSIGHT]
                  if any(r["strategy"] == s and r["experiment"] == "overall" for r in rows)]
    if not strategies:
        return []
    out = ["### Overall comparison (paper Fig. 6)", "",
           "Mean mission time [s] per environment (failures in brackets, counted at 300 s); "
           "random start and goal draws, the same draws for every strategy.", "",
           "| env | " + " | ".join(SHORT[s] for s in strategies) + " |",
           "|---|" + "---|" * len(strategies)]
    def fails(sc: str, st: str) -> int:
        return sum(1 for r in rows if r["experiment"] == "overall" and r["scenario"] == sc
                   and r["strategy"] == st and str(r["success"]) in ("0", "False"))

    six = [f"warehouse-{c}" for c in CONFIGS]
    envs = ["room"] + six + [f"warehouse-{c}" for c in ALL_BLOCKED]
    for sc in envs:
        cells = []
        for st in strategies:
            t = times(rows, "overall", sc, st)
            f = fails(sc, st)
            cells.append("–" if not t else f"{np.mean(list(t.values())):.1f}" + (f" ({f})" if f else ""))
        if any(c != "–" for c in cells):
            out.append(f"| {sc} | " + " | ".join(cells) + " |")
    # the warehouse pooled: paired over (config, seed)
    pooled = {st: {(sc, s): t for sc in six for s, t in times(rows, "overall", sc, st).items()}
              for st in strategies}
    reference = pooled.get(HINDSIGHT, {})
    expected = pooled.get("namounc_expected", {})
    out += ["", "Warehouse, all six configurations pooled (*hindsight*: per draw, the option of the first "
            "decision that turned out fastest when every option was executed, `namo-bench calibration`; "
            "the ratio is to it, paired over the draws it covers):", "",
            "| strategy | n | mean ± 95% CI [s] | failures | ratio to hindsight | NAMOUnc − strategy "
            "| NAMOUnc-E − strategy |",
            "|---|---|---|---|---|---|---|"]
    for st in strategies:
        pooled_t = np.array(list(pooled[st].values()))
        if len(pooled_t) == 0:
            continue
        f = sum(fails(sc, st) for sc in six)
        common = [k for k in pooled[st] if k in reference]
        ratio = (f"{np.mean([pooled[st][k] for k in common]) / np.mean([reference[k] for k in common]):.3f}"
                 if common else "–")
        diff = "" if st == "namounc" else fmt_diff(paired(pooled["namounc"], pooled[st]))
        diff_e = "" if st == "namounc_expected" or not expected else fmt_diff(paired(expected, pooled[st]))
        out.append(f"| {SHORT[st]} | {len(pooled_t)} | {pooled_t.mean():.1f} ± {ci95(pooled_t):.1f} | {f} | "
                   f"{ratio} | {diff} | {diff_e} |")
    room = {st: times(rows, "overall", "room", st) for st in strategies}
    out += ["", "Room: " + "; ".join(
        f"{SHORT[st]} {np.mean(list(room[st].values())):.1f} s, {fails('room', st)}/{len(room[st])} failed"
        + (f" (paper {PAPER_ROOM[st]})" if st in PAPER_ROOM else "") for st in strategies if room[st]) + "."]
    panels = {"room": {SHORT[s]: list(room[s].values()) for s in strategies if room[s]},
              "warehouse": {SHORT[s]: list(pooled[s].values()) for s in strategies if pooled[s]}}
    boxes(img / "overall.png", "Overall comparison", panels, rotate=True)
    per_config = {c: {SHORT[s]: list(times(rows, "overall", f"warehouse-{c}", s).values()) for s in strategies}
                  for c in CONFIGS + ALL_BLOCKED}
    per_config = {c: panel for c, panel in per_config.items() if c in CONFIGS or any(panel.values())}
    boxes(img / "overall_configs.png", "Warehouse configurations", per_config, rotate=True, cols=3)
    out += ["", "![overall](results/overall.png)", "", "![configurations](results/overall_configs.png)"]
    return out + [""]


def expected_ablation_section(rows: list[dict]) -> list[str]:
    """Whether blockage and action uncertainty still pay when the options are priced as expected
    time with recourse: ``namounc_expected`` against its ablations, paired on the same draws, in the
    blockage and action grids and over the overall comparison's warehouse."""
    e, e_nb, e_na = "namounc_expected", "namounc_expected_no_blockage_unc", "namounc_expected_no_action_unc"
    cells = []
    for experiment, scenarios, ablation in (
            ("blockage", ["warehouse-AB", "warehouse-ABE"], e_nb),
            ("action", [f"warehouse-{c}-sr{sr}" for sr in ("0.9", "0.2") for c in ("ABC", "AB", "BC")], e_na),
            ("overall", [f"warehouse-{c}" for c in CONFIGS], e_nb),
            ("overall", [f"warehouse-{c}" for c in CONFIGS], e_na),
            ("overall", [f"warehouse-{c}" for c in ALL_BLOCKED], e_nb),
            ("overall", [f"warehouse-{c}" for c in ALL_BLOCKED], e_na)):
        pool_w: dict = {}
        pool_wo: dict = {}
        for sc in scenarios:
            w, wo = times(rows, experiment, sc, e), times(rows, experiment, sc, ablation)
            if w and wo:
                if experiment != "overall" or len(scenarios) == 1:  # the overall's six: pooled only
                    cells.append((experiment, sc, ablation, w, wo))
                pool_w.update({(sc, s): t for s, t in w.items()})
                pool_wo.update({(sc, s): t for s, t in wo.items()})
        if len({k[0] for k in pool_w}) > 1:
            label = "**warehouse pooled**" if experiment == "overall" else "**pooled**"
            cells.append((experiment, label, ablation, pool_w, pool_wo))
    if not cells:
        return []
    out = ["### Do blockage and action uncertainty pay under NAMOUnc-E?", "",
           "NAMOUnc-E (`namounc_expected`) against the same pricing without one uncertainty, on the same "
           "draws: mean ± std [s], the paired difference w/ − w/o with its 95% CI and p (negative: the "
           "uncertainty pays).", "",
           "| experiment | env | without | w/o (ours) | w/ (ours) | w/ − w/o |", "|---|---|---|---|---|---|"]
    for experiment, sc, ablation, w, wo in cells:
        what = "blockage unc." if ablation == e_nb else "action unc."
        out.append(f"| {experiment} | {sc} | {what} | {fmt_mean(wo.values())} | {fmt_mean(w.values())} | "
                   f"{fmt_diff(paired(w, wo))} |")
    return out + [""]


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson's 95% interval of a share ``k / n``."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    c = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    m = (p + z * z / (2 * n)) / (1 + z * z / n)
    return max(m - c, 0.0), min(m + c, 1.0)


def cluster_bootstrap_share(counts: list[tuple[int, int]], resamples: int = 10000,
                            seed: int = 0) -> tuple[float, float]:
    """95% percentile interval of a share ``sum(k) / sum(n)`` whose trials come in clusters
    ``counts = [(k, n), ...]`` that are not independent within (one draw's missions share its
    sensing noise): the clusters are resampled with replacement, seeded."""
    c = [(k, n) for k, n in counts if n > 0]
    if not c:
        return math.nan, math.nan
    k, n = np.array(c, dtype=float).T
    idx = np.random.default_rng(seed).integers(0, len(c), size=(resamples, len(c)))
    shares = k[idx].sum(axis=1) / n[idx].sum(axis=1)
    return float(np.percentile(shares, 2.5)), float(np.percentile(shares, 97.5))


def _world(row: dict) -> str:
    """The world of a row's scenario (``warehouse-ABE`` -> ``warehouse``)."""
    return str(row.get("scenario", "")).split("-")[0]


def _floats(rows: list[dict], field: str) -> np.ndarray:
    vals = [r.get(field) for r in rows]
    return np.array([float(v) for v in vals if v not in (None, "", "None")], dtype=float)


def realism_section(rows: list[dict]) -> list[str]:
    """The robot's imperfections as the missions met them: contacts, the localiser's honesty,
    the beliefs' coverage at decisions (fields of ``results.csv``)."""
    if not rows or "loc_inside_95" not in rows[0]:
        return []
    n = len(rows)
    contacts = sum(int(float(r["collisions"])) for r in rows)
    touched = sum(1 for r in rows if float(r["collisions"]) > 0)
    split = "contacts_walls" in rows[0]
    inside, p95, p95_th = _floats(rows, "loc_inside_95"), _floats(rows, "loc_p95_position_m"), \
        _floats(rows, "loc_p95_heading_rad")
    checked = int(_floats(rows, "beliefs_checked").sum())
    held = int(_floats(rows, "beliefs_held").sum())
    out = ["### The robot as uncertain as a real one", "",
           f"Over all {n} missions: **{contacts} contacts** with walls, shelves or MOs "
           f"({touched} missions with any).", ""]
    if split:
        out += ["| world | missions | wall or shelf contacts (missions) | MO contacts (missions) |",
                "|---|---|---|---|"]
        for world in ("room", "warehouse"):
            sub = [r for r in rows if _world(r) == world]
            w = [int(float(r["contacts_walls"])) for r in sub]
            m = [int(float(r["contacts_mos"])) for r in sub]
            out.append(f"| {world} | {len(sub)} | {sum(w)} ({sum(x > 0 for x in w)}) | "
                       f"{sum(m)} ({sum(x > 0 for x in m)}) |")
        out += ["", "An MO contact may be with the MO being loaded (the approach ends 0.2 m from "
                "its believed face), which the aim allows; the room has only that one MO.", ""]
    if len(inside):
        out += ["| localisation, per mission | median | 5th–95th percentile | aim |", "|---|---|---|---|",
                f"| true position inside the published 95% region | {np.median(inside):.3f} | "
                f"{np.percentile(inside, 5):.3f}–{np.percentile(inside, 95):.3f} | 0.85–0.99 |",
                f"| 95th-percentile position error [m] | {np.median(p95):.3f} | "
                f"{np.percentile(p95, 5):.3f}–{np.percentile(p95, 95):.3f} | 0.05–0.15 |",
                f"| 95th-percentile heading error [deg] | {math.degrees(np.median(p95_th)):.2f} | "
                f"{math.degrees(np.percentile(p95_th, 5)):.2f}–{math.degrees(np.percentile(p95_th, 95)):.2f} | 1–3 |", ""]
    if checked:
        lo, hi = wilson(held, checked)
        draws: dict[tuple, list[int]] = {}
        for r in rows:
            d = draws.setdefault((_world(r), r.get("seed")), [0, 0])
            d[0] += int(float(r.get("beliefs_held") or 0))
            d[1] += int(float(r.get("beliefs_checked") or 0))
        counts = [(k, n) for k, n in draws.values() if n]
        clo, chi = cluster_bootstrap_share(counts)
        out += [f"Beliefs at the decisions: the blocking MO's 95% region held its true centre at "
                f"{held} of {checked} estimates ({held / checked:.3f}, 95% CI {lo:.3f}–{hi:.3f}; aim ≥ 0.93). "
                f"A world's seed fixes its start and its sensing noise, so the missions of one draw (the "
                f"strategies, the ablations, the configurations) share their first sightings and their "
                f"misses: resampling the "
                f"{len(counts)} draws (world, seed) that had an estimate, the 95% CI is {clo:.3f}–{chi:.3f}; "
                f"{sum(1 for k, n in counts if k < n)} of them had an estimate that missed.", ""]
    return out


def calibration_section(cal: Path) -> list[str]:
    """``namo-bench calibration``'s figures per configuration and over all, from its draws
    (``cal/draws/*.json``) with :func:`namo_bt.bench.calibration.summarise`: does each interval
    meet what its option really cost?"""
    import json

    from namo_bt.bench.calibration import summarise

    draws = [json.loads(f.read_text()) for f in sorted((cal / "draws").glob("*.json"))]
    draws = [d for d in draws if d["options"]]
    if not draws:
        return []
    strategy = draws[0].get("strategy", "namounc")
    out = [f"### Calibration of {SHORT.get(strategy, strategy)}: each option executed from the same state", "",
           f"`namo-bench calibration --strategy {strategy} --out {cal.as_posix()}`"
           + (f"; seeds {min(int(d['seed']) for d in draws)}–{max(int(d['seed']) for d in draws)}." ), "",
           "At the first decision of every draw, each option was executed in turn from the same seeded "
           "state (`namo-bench calibration`); the realised cost is the robot time from the decision to "
           "the goal. *Without blockage term*: the options whose run met no further MO, against their "
           "interval without the expected cost of unseen MOs (see `namo_bt/bench/calibration.py`).", "",
           "| configuration | decisions | options | in interval | in interval w/o blockage term (n) "
           "| chose the fastest | mean regret [s] |", "|---|---|---|---|---|---|---|"]

    def fmt(x: float | None, digits: int = 2) -> str:
        return "–" if x is None else f"{x:.{digits}f}"

    for sc in sorted({d["scenario"] for d in draws}) + ["all"]:
        m = summarise([d for d in draws if sc in ("all", d["scenario"])])
        name = "**all**" if sc == "all" else sc
        out.append(f"| {name} | {m['n_decisions']} | {m['n_options']} | {fmt(m['interval_coverage'])} | "
                   f"{fmt(m['interval_coverage_unblocked'])} ({m['n_unblocked']}) | {fmt(m['chose_fastest'])} | "
                   f"{fmt(m['mean_regret_s'], 1)} |")
    m = summarise(draws)
    out += ["", f"`summary.json`: belief_coverage {m['belief_coverage']} (aim ≥ 0.93), interval_coverage "
            f"{m['interval_coverage']} (aim ≥ 0.9), n_options {m['n_options']}, chose_fastest "
            f"{m['chose_fastest']}, mean_regret_s {m['mean_regret_s']}, hindsight_s {m['hindsight_s']}; the "
            f"observable bound (the best single choice per group of draws that saw the same at their first "
            f"decision, {m['n_groups']} groups): chose the fastest {m['observable_chose_fastest']}, regret "
            f"{m['observable_regret_s']} s.", ""]
    return out


def fusion_section(rows: list[dict], independent: Path) -> list[str]:
    """Belief coverage at the decisions with the shipped fusion (pose error shared between
    sightings) beside independent Kalman updates (``independent/results.csv``), on the same
    missions' cells."""
    if not (independent / "results.csv").exists() or not rows or "beliefs_checked" not in rows[0]:
        return []
    import csv

    with open(independent / "results.csv", newline="") as f:
        other = list(csv.DictReader(f))
    cells = {(r["experiment"], r["scenario"], r["strategy"], r["seed"]) for r in other}
    ours = [r for r in rows if (r["experiment"], r["scenario"], r["strategy"], r["seed"]) in cells]
    if not ours:
        return []
    out = ["### Belief fusion: the pose error shared between sightings, or independent updates", "",
           f"The same {len(ours)} missions (NAMOUnc, {', '.join(sorted({r['scenario'] for r in ours}))}) with "
           "the shipped fusion and with `configs/estimators-independent-fusion.yaml`: how often the "
           "blocking MO's 95% belief region held its true centre at a decision (aim ≥ 0.93).", "",
           "| fusion | estimates | held | share (95% CI) | mean mission time [s] | failures |",
           "|---|---|---|---|---|---|"]
    for name, rs in (("pose error shared (shipped)", ours), ("independent Kalman updates", other)):
        checked = int(_floats(rs, "beliefs_checked").sum())
        held = int(_floats(rs, "beliefs_held").sum())
        lo, hi = wilson(held, checked)
        t = _floats(rs, "mission_time")
        fails = sum(1 for r in rs if str(r["success"]) in ("0", "False"))
        share = f"{held / checked:.3f} ({lo:.3f}–{hi:.3f})" if checked else "–"
        out.append(f"| {name} | {checked} | {held} | {share} | {t.mean():.1f} ± {ci95(t):.1f} | {fails} |")
    return out + [""]


FAILED_AT = 300.0  # [s] a failed mission's time in results.csv (the paper's time limit)


def boxes(path: Path, title: str, panels: dict[str, dict[str, list]], rotate: bool = False,
          cols: int = 0) -> dict[str, tuple[float, float]]:
    """One box plot per panel (name -> {series: values}) of the missions that reached the goal;
    each series' failures (at 300 s) are counted above its box instead, so that a strategy that
    always fails does not squash the others' boxes into a band. Returns each drawn panel's
    y range [s]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = {k: v for k, v in panels.items() if any(len(x) for x in v.values())}
    n = len(panels)
    if n == 0:
        return {}
    cols = min(cols or n, n)
    rows_ = math.ceil(n / cols)
    # a panel widens with its boxes, so that its labels and the figure's title fit
    heading = title + " (missions that reached the goal; failures counted above)"
    width = max(3.4, 0.45 * max(len(v) for v in panels.values()) + 1.2, (0.09 * len(heading) - 0.5) / cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(width * cols + 0.5, 3.4 * rows_ + 0.6), squeeze=False)
    ranges = {}
    for ax, (name, series) in zip(axes.ravel(), panels.items(), strict=False):  # spare axes stay empty
        labels = [k for k, v in series.items() if len(v)]
        values = [np.asarray(series[k], dtype=float) for k in labels]
        ax.boxplot([v[v < FAILED_AT] for v in values], tick_labels=labels)
        if any((v >= FAILED_AT).any() for v in values):  # headroom for the counts
            lo, hi = ax.get_ylim()
            ax.set_ylim(lo, hi + 0.12 * (hi - lo))
        for i, v in enumerate(values, start=1):
            failed = int((v >= FAILED_AT).sum())
            if failed:  # in data x, axes y: above the box whatever the y range
                ax.text(i, 0.97, f"{failed} failed", transform=ax.get_xaxis_transform(), ha="center",
                        va="top", fontsize=7, color="tab:red")
        ax.set_title(name)
        ax.set_ylabel("mission time [s]")
        ax.grid(axis="y", alpha=0.3)
        ranges[name] = ax.get_ylim()
        if rotate:
            # anchored at their right end under the tick: long neighbours do not run into each other
            plt.setp(ax.get_xticklabels(), rotation=40, ha="right", rotation_mode="anchor", fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.suptitle(heading)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return ranges


def generated_block(rows: list[dict], img: Path, elapsed_min: float | None, command: str,
                    results: Path | None = None) -> str:
    """The generated part of ``docs/results.md``; with ``results`` (the folder of ``rows``), also
    the calibration (``results/calibration``) and the fusion side by side
    (``results/fusion-independent``) where they were run."""
    img.mkdir(parents=True, exist_ok=True)
    n = len(rows)
    head = [BEGIN, "", f"Made by `{command}` ({n} missions"
            + (f", {elapsed_min:.1f} min on this machine" if elapsed_min is not None else "") + ").", ""]
    body = realism_section(rows)
    if results is not None:
        body += fusion_section(rows, results / "fusion-independent")
    body += (blockage_section(rows, img) + action_section(rows, img) + sr_bias_section(rows)
             + overall_section(rows, img, results) + expected_ablation_section(rows))
    if results is not None:
        for name in CALIBRATIONS:
            body += calibration_section(results / name)
    return "\n".join(head + body + [END])


def write_results_doc(doc: Path, rows: list[dict], elapsed_min: float | None, command: str,
                      results: Path | None = None) -> None:
    """Rewrite the generated part of ``doc`` (created with a heading when missing); PNGs go to
    ``doc``'s folder, ``results/``."""
    block = generated_block(rows, doc.parent / "results", elapsed_min, command, results)
    if doc.exists():
        text = doc.read_text()
        if BEGIN in text and END in text:
            text = text[: text.index(BEGIN)] + block + text[text.index(END) + len(END):]
        else:
            text = text.rstrip() + "\n\n" + block + "\n"
    else:
        text = "# Results\n\n" + block + "\n"
    doc.write_text(text)
