#!/usr/bin/env bash
# The classical rows of every offline suite (issue 2's tables); writes benchmarks/results/offline/.
set -euo pipefail
out=${1:-benchmarks/results/offline}
data=${2:-../shared/benchmarks}
for suite in paper mtsplib minmax seed3333; do
  halo bench offline --suite "$suite" --data "$data" --methods ortools-1s,sweep,sweep+polish \
    --output-dir "$out"
done
