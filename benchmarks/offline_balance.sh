#!/usr/bin/env bash
# Balanced decoding beside greedy, best of 8 and the sweep, same instances and router, no polish;
# writes benchmarks/results/offline_balance/. The suites run side by side, one core each.
set -euo pipefail
out=${1:-benchmarks/results/offline_balance}
data=${2:-../shared/benchmarks}
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1
rows=sweep,halo,halo-x8,halo-balance
halo bench offline --suite paper --data "$data" --output-dir "$out" --methods "$rows" &
{
  halo bench offline --suite seed3333 --data "$data" --output-dir "$out" --methods "$rows"
  halo bench offline --suite generalisation --data "$data" --output-dir "$out" --methods "$rows"
} &
wait
