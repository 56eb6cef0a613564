#!/usr/bin/env bash
# Re-run the rows that the executive's pricing decides, in OUT (default results), keeping the rest.
#
# Part 3 of issue 24 changed what the executive prices a removal with (the measured drive model,
# namo_bt/models/drive_model.json, instead of the simulator's slip and drive noise) and nothing the
# robot does. So the priced strategies (NAMOUnc and its ablations, informed, NAMOUnc-E and its
# ablations) and both calibrations are run again. The unpriced rows of priority removal, random
# choice and priority bypass in the warehouse were made before issue 26's changes to the
# executive (perception outside the tree, one link), which move their mission times by tenths of
# a second, so they are run again too, on the same code as the priced rows. LaMB's rows were made
# after issue 26 and are kept; so are priority bypass's 70 room rows, each a failure at the 300 s
# time limit (about an hour of the two cores to find the same). The missions run cheapest-to-read first
# (calibration, the warehouse overall, then the ablation grids, the room last) and every step
# resumes: run the same command again after an interruption, without --fresh.
#
#   bash scripts/rerun_priced.sh [--fresh] [OUT] [WORKERS]
#
# --fresh drops those rows and both calibrations' draws from OUT first (once, at the start);
# --fresh-unpriced drops only the unpriced rows named above (once, for a run begun before they
# were added to it).
set -euo pipefail
cd "$(dirname "$0")/.."
fresh=0
fresh_unpriced=0
if [[ "${1:-}" == "--fresh" ]]; then fresh=1; fresh_unpriced=1; shift; fi
if [[ "${1:-}" == "--fresh-unpriced" ]]; then fresh_unpriced=1; shift; fi
out=${1:-results}
workers=${2:-2}
bench=${NAMO_BENCH:-.venv/bin/namo-bench}
priced=namounc,namounc_no_action_unc,namounc_no_blockage_unc,informed,namounc_expected,namounc_expected_no_action_unc,namounc_expected_no_blockage_unc
unpriced=priority_removal,random_choice
warehouse=warehouse-AB,warehouse-ABC,warehouse-ABD,warehouse-ABE,warehouse-BC,warehouse-BCE,warehouse-ABDE

drop_rows() {  # drop_rows STRATEGIES SCENARIO_PREFIX: the rows of those strategies on those scenarios
  .venv/bin/python - "$out/results.csv" "$1" "$2" <<'EOF'
import csv, sys
path, strategies, prefix = sys.argv[1], set(sys.argv[2].split(",")), sys.argv[3]
with open(path, newline="") as f:
    rows = list(csv.reader(f))
header = rows[0]
strategy, scenario = header.index("strategy"), header.index("scenario")
kept = [header] + [r for r in rows[1:]
                   if not (r[strategy] in strategies and r[scenario].startswith(prefix))]
with open(path, "w", newline="") as f:
    csv.writer(f).writerows(kept)
print(f"{path}: dropped {len(rows) - len(kept)} rows of {sorted(strategies)} on {prefix or 'every'}* scenarios")
EOF
}
if (( fresh )); then
  drop_rows "$priced" ""
  rm -rf "$out/calibration/draws" "$out/calibration/results.csv" \
         "$out/calibration-expected/draws" "$out/calibration-expected/results.csv"
fi
if (( fresh_unpriced )); then
  drop_rows "$unpriced" ""
  drop_rows priority_bypass warehouse
fi
step() { echo "== $(date -u +%H:%M:%S) $*"; "$bench" "$@"; }
step calibration --strategy namounc_expected --workers "$workers" --out "$out/calibration-expected"
step calibration --strategy namounc --workers "$workers" --out "$out/calibration"
step overall --strategies "$priced" --scenarios "$warehouse" --workers "$workers" --out "$out"
step blockage --workers "$workers" --out "$out"
step action --workers "$workers" --out "$out"
step sr-bias --workers "$workers" --out "$out"
step overall --strategies "$unpriced" --workers "$workers" --out "$out"
step overall --strategies priority_bypass --scenarios "$warehouse" --workers "$workers" --out "$out"
step all --workers "$workers" --out "$out"  # the room's priced rows; then every summary and plot
echo "== $(date -u +%H:%M:%S) done"
