#!/usr/bin/env bash
# The realtime subset of issue 27: every strategy of the overall grid, the room and
# warehouse-AB, seeds 0-4, at --clock realtime --rtf 1, where deliberation costs robot time.
# Resumes: a run directory with a report.json is not run again.
#   scripts/realtime_subset.sh OUT [JOBS]     (JOBS missions at a time, default 2)
# then: python -m namo_bt.bench.lamb_cost OUT/* --out results/lamb/realtime --outcomes
set -euo pipefail
out=${1:?usage: realtime_subset.sh OUT [JOBS]}
jobs=${2:-2}
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
strategies=$("$here/.venv/bin/python" -c 'from namo_bt.bench.experiments import ALL_STRATEGIES; print(" ".join(ALL_STRATEGIES))')
for seed in 0 1 2 3 4; do
  for scenario in room warehouse-AB; do
    for strategy in $strategies; do
      echo "$scenario $strategy $seed"
    done
  done
done | xargs -P "$jobs" -L 1 bash -c '
  d="'"$out"'/$0-$1-$2"
  [ -f "$d/report.json" ] && exit 0
  rm -rf "$d"
  "'"$here"'/.venv/bin/namo-mission" --scenario "$0" --strategy "$1" --seed "$2" --fresh --quiet \
      --clock realtime --rtf 1 --no-record --out "$d" >"$d.log" 2>&1 || true
  echo "$(date +%T) $0 $1 $2: $(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(r[\"reason\"], r[\"mission_time\"])" "$d/report.json" 2>/dev/null || echo no report)"
'
