#!/usr/bin/env bash
# HALO rows beside the classical ones, same instances, one command per suite (issue 3's tables);
# writes benchmarks/results/offline_halo/.
set -euo pipefail
out=${1:-benchmarks/results/offline_halo}
data=${2:-../shared/benchmarks}
halo bench offline --suite paper --data "$data" --output-dir "$out" \
  --methods sweep,sweep+polish,halo,halo-x8,halo+polish,halo-x8+polish
halo bench offline --suite generalisation --data "$data" --output-dir "$out" \
  --methods sweep,sweep+polish,halo,halo-x8,halo+polish
halo bench offline --suite seed3333 --data "$data" --output-dir "$out" \
  --methods sweep,halo,halo-x8,halo-x8+polish
