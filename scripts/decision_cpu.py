"""The decision cycle of ``namo-bench perf --sections decision`` (both criteria), wall and CPU
time (``time.process_time``) per cycle, for any checkout (also one whose perf has no ``cpu_p50``).

Usage: ``(cd CHECKOUT && PYTHONPATH=CHECKOUT .venv/bin/python scripts/decision_cpu.py N LABEL)``;
run two checkouts alternately in the same minutes to compare them on a shared machine.
"""
import sys, os, time, json, numpy as np
from namo_bt.bench import perf_decision as PD
from namo_bt.pricing.options import estimate_options
from namo_bt.pricing.costs import CostSettings
from namo_bt.mission import load_bypass_model
n = int(sys.argv[1]); out = {}
model = load_bypass_model(); k, pose, goal, mission = PD.blockage_world(); est = k.estimators
for crit in ("laplace", "expected"):
    s = CostSettings(model, est.max_attempts, est.confidence, mission.time_limit, criterion=crit)
    b = min(k.tracks); estimate_options(k, pose, goal, b, s)
    w, c = [], []
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.process_time(); estimate_options(k, pose, goal, b, s)
        w.append(1e3*(time.perf_counter()-t0)); c.append(1e3*(time.process_time()-c0))
    out[crit] = {"p50": round(float(np.percentile(w, 50)), 1), "cpu_p50": round(float(np.percentile(c, 50)), 1), "cpu_min": round(min(c), 1)}
print(sys.argv[2], json.dumps(out), "load", round(os.getloadavg()[0], 2), time.strftime("%H:%M:%S"))
