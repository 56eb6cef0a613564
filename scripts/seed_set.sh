#!/usr/bin/env bash
# Run the same-seed comparison set: 7 scenarios x (namounc, priority_removal, informed) x seeds 0, 1
# (42 lockstep missions, --fresh) from the checkout SRC into OUT; done missions are skipped.
# Compare two sets with scripts/compare_reports.py OUT_A OUT_B.
# SCENARIOS, STRATEGIES and SEEDS (space-separated) choose another set, e.g.
#   SCENARIOS="room warehouse-AB" STRATEGIES="namounc priority_removal" SEEDS="$(seq 0 11)" ...
# EXTRA: more namo-mission flags for every mission, e.g. EXTRA="--record-images"
set -euo pipefail
SRC=${1:?checkout}; OUT=${2:?output directory}
PY=${PY:-$SRC/.venv/bin/namo-mission}
mkdir -p "$OUT"
for sc in ${SCENARIOS:-room warehouse-ABC warehouse-AB warehouse-BC warehouse-ABE warehouse-ABD warehouse-BCE}; do
  for st in ${STRATEGIES:-namounc priority_removal informed}; do
    for seed in ${SEEDS:-0 1}; do
      d="$OUT/$sc-$st-$seed"
      [ -f "$d/report.json" ] && continue
      (cd "$SRC" && PYTHONPATH="$SRC" timeout 300 "$PY" --scenario "$sc" --strategy "$st" --seed "$seed" \
          --quiet --fresh --out "$d" ${EXTRA:-} > /dev/null 2>&1) || true
    done
  done
done
