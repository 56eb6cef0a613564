"""Where the decision cycle's CPU time goes: a few functions wrapped with ``time.process_time``
(inclusive times, ms per cycle and calls per cycle; the wrappers add a little).

Usage: ``(cd CHECKOUT && PYTHONPATH=CHECKOUT .venv/bin/python scripts/decision_breakdown.py
[expected|laplace] [N])``. Works on checkouts before and after the Douglas-Peucker change.
"""
import os, sys, time, functools, collections
import numpy as np
from namo_bt.bench import perf_decision as PD
from namo_bt.pricing import costs as C, recourse_costs as R, removal_plan as RP, options as O
from namo_bt.planning import paths as PP, routes as RT, clearance as CL, stock as ST
acc = collections.defaultdict(float); cnt = collections.Counter()
def wrap(mod, name, label=None):
    f = getattr(mod, name); label = label or f"{mod.__name__.split('.')[-1]}.{name}"
    @functools.wraps(f)
    def g(*a, **k):
        t = time.process_time()
        try: return f(*a, **k)
        finally: acc[label] += time.process_time() - t; cnt[label] += 1
    setattr(mod, name, g)
crit = sys.argv[1] if len(sys.argv) > 1 else "expected"
n = int(sys.argv[2]) if len(sys.argv) > 2 else 20
wrap(C, "_removal_plans"); wrap(C, "_fallback_poses"); wrap(C, "path_risk"); wrap(C, "_removal_estimate")
wrap(C._LegPrices, "run", "GP predict (_LegPrices.run)"); wrap(C, "paper_options")
wrap(O, "price_with_recourse"); wrap(C, "routes_to", "costs.routes_to")
wrap(RP, "stock_and_carry"); wrap(RP, "clear_stand"); wrap(RP, "backout_point")
wrap(PP.GridPlanner, "build", "GridPlanner.build (smoothing)")
wrap(RT.SharedRoutes, "_search", "SharedRoutes._search (Dijkstra)")
wrap(PP, "keep_clear", "keep_clear")
wrap(PP, "_turns", "_turns"); wrap(PP, "shortcut", "shortcut")
wrap(RP, "way_on_after_unload")
import namo_bt.knowledge as KN
wrap(KN.Knowledge, "planning_grid", "Knowledge.planning_grid")
wrap(CL, "_full_field", "clearance._full_field"); wrap(CL, "_grown_field", "clearance._grown_field")
wrap(CL, "simplify" if hasattr(CL, "simplify") else "approximate_polygon", "Douglas-Peucker (simplify / approximate_polygon)"); wrap(PP, "segments_free", "shortcut.segments_free")
wrap(CL, "polyline_free", "keep_clear.polyline_free")
wrap(ST, "find_stock_pose", "find_stock_pose"); wrap(RT, "MCP_Geometric", "MCP_Geometric() construct")
wrap(PP.GridPlanner, "cell_path", "GridPlanner.cell_path"); wrap(RT.RoutesTo, "_trace", "RoutesTo._trace")
wrap(RP, "carry_leg"); wrap(RT.RoutesTo, "path_along"); wrap(RP, "find_stock_pose", "rp.find_stock_pose")
import namo_bt.estimators.recourse as ER
wrap(ER.TimeDistribution, "quantiles", "TimeDistribution.quantiles"); wrap(ER.TimeDistribution, "then", "TD.then")
wrap(ER.TimeDistribution, "mixture", "TD.mixture"); wrap(R, "load_outcomes", "load_outcomes"); wrap(R, "along_path", "along_path")
wrap(R, "unseen_removal_time", "unseen_removal_time")
PD.decision_cycle_times(n=2, criterion=crit)
acc.clear(); cnt.clear()
c0, w0 = time.process_time(), time.perf_counter()
r = PD.decision_cycle_times(n=n, criterion=crit)
print(crit, "n", n, "p50 wall", round(r["p50"],1), "cpu/cycle incl. setup+warmup", round((time.process_time()-c0)*1e3/(n+1),1), os.getloadavg())
for k, v in sorted(acc.items(), key=lambda kv: -kv[1]):
    print(f"{k:45s} {v*1e3/(n+1):8.2f} ms/cycle  calls/cycle {cnt[k]/(n+1):.1f}")
