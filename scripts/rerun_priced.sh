#!/usr/bin/env bash
# Re-run the rows that the executive's pricing decides, in OUT (default results), keeping the rest.
#
# Part 3 of issue 24 changed what the executive prices a removal with (the measured drive model,
# namo_bt/models/drive_model.json, instead of the simulator's slip and drive noise) and nothing the
# robot does. So the strategies that never price (priority removal, priority bypass, random choice,
# LaMB) keep their rows; the priced ones (NAMOUnc and its ablations, informed, NAMOUnc-E and its
# ablations) and both calibrations are run again. The missions run cheapest-to-read first
# (calibration, the warehouse overall, then the ablation grids, the room last) and every step
# resumes: run the same command again after an interruption, without --fresh.
#
#   bash scripts/rerun_priced.sh [--fresh] [OUT] [WORKERS]
#
# --fresh drops the priced rows and both calibrations' draws from OUT first (once, at the start).
set -euo pipefail
cd "$(dirname "$0")/.."
fresh=0
if [[ "${1:-}" == "--fresh" ]]; then fresh=1; shift; fi
out=${1:-results}
workers=${2:-2}
bench=${NAMO_BENCH:-.venv/bin/namo-bench}
priced=namounc,namounc_no_action_unc,namounc_no_blockage_unc,informed,namounc_expected,namounc_expected_no_action_unc,namounc_expected_no_blockage_unc
warehouse=warehouse-AB,warehouse-ABC,warehouse-ABD,warehouse-ABE,warehouse-BC,warehouse-BCE,warehouse-ABDE

if (( fresh )); then
  .venv/bin/python - "$out/results.csv" "$priced" <<'EOF'
import csv, sys
path, priced = sys.argv[1], set(sys.argv[2].split(","))
with open(path, newline="") as f:
    rows = list(csv.reader(f))
kept = [rows[0]] + [r for r in rows[1:] if r[2] not in priced]
with open(path, "w", newline="") as f:
    csv.writer(f).writerows(kept)
print(f"{path}: kept {len(kept) - 1} of {len(rows) - 1} rows (the unpriced strategies')")
EOF
  rm -rf "$out/calibration/draws" "$out/calibration/results.csv" \
         "$out/calibration-expected/draws" "$out/calibration-expected/results.csv"
fi
step() { echo "== $(date -u +%H:%M:%S) $*"; "$bench" "$@"; }
step calibration --strategy namounc_expected --workers "$workers" --out "$out/calibration-expected"
step calibration --strategy namounc --workers "$workers" --out "$out/calibration"
step overall --strategies "$priced" --scenarios "$warehouse" --workers "$workers" --out "$out"
step blockage --workers "$workers" --out "$out"
step action --workers "$workers" --out "$out"
step sr-bias --workers "$workers" --out "$out"
step all --workers "$workers" --out "$out"  # the room's priced rows; then every summary and plot
echo "== $(date -u +%H:%M:%S) done"
