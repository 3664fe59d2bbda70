#!/usr/bin/env bash
# Regenerate the results tables of the docs, one folder each under benchmarks/results/.
#
#   bash benchmarks/tables.sh [TABLE ...] [--data DIR]
#
# TABLE: router, seed3333, paper, generalisation, mtsplib, minmax, quality, budgets, costs, online
# (default: all).
# DIR: the folder of the public benchmark sets (default ../shared/benchmarks when present).
# Each offline run is one worker process of one thread (numba and torch), two workers side by
# side, so the times are per instance on one core; the online bench does the same.
set -euo pipefail
cd "$(dirname "$0")/.."
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
DATA=()
TABLES=()
while [ $# -gt 0 ]; do
  case "$1" in
    --data) DATA=(--data "$2"); shift 2 ;;
    *) TABLES+=("$1"); shift ;;
  esac
done
[ ${#TABLES[@]} -gt 0 ] || TABLES=(router seed3333 paper generalisation mtsplib minmax quality budgets costs online)
OUT=benchmarks/results
LEARNED=halo-paper,halo-greedy,halo,halo+polish,anytime@sweep,anytime-1s
for table in "${TABLES[@]}"; do
  case "$table" in
    router) python benchmarks/router.py ;;
    seed3333|paper|generalisation)
      halo bench offline --suite "$table" "${DATA[@]}" --methods "sweep,sweep+polish,$LEARNED" \
        --jobs 2 --output-dir "$OUT/offline_$table" ;;
    mtsplib|minmax)
      halo bench offline --suite "$table" "${DATA[@]}" \
        --methods "ortools-1s,sweep,sweep+polish,$LEARNED" --jobs 2 --output-dir "$OUT/offline_$table" ;;
    quality) python benchmarks/quality_time.py "${DATA[@]}" --jobs 2 ;;
    budgets) python benchmarks/budgets.py "${DATA[@]}" ;;
    costs) python benchmarks/costs.py "${DATA[@]}" ;;
    online)
      halo bench online --fleets 10x100 --seeds 20 --jobs 2 --output-dir "$OUT/online_10x100" \
        --policies halo,roster,halo-local,own-route,greedy,cbba,ortools-rh,polish-rh,oracle ;;
    *) echo "unknown table $table" >&2; exit 2 ;;
  esac
done
