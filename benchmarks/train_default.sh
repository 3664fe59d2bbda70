#!/usr/bin/env bash
# Reproduce the shipped weights src/halo_vrp/weights/default.pt (and paper.pt with MODEL=paper).
#
#   bash benchmarks/train_default.sh [OUT_DIR]        # resumable: rerun the same line after a kill
#
# The run is deterministic for a given thread count (same seed, same curve). The shipped model
# is OUT_DIR/best.pt (best mean greedy makespan on the two fixed validation sets).
set -euo pipefail
OUT=${1:-runs/train_${MODEL:-default}}
STEPS=${STEPS:-28000}
RESUME=False
[ -f "$OUT/checkpoint.pt" ] && RESUME=True
python - <<PY
from pathlib import Path
from halo_vrp.train import TrainConfig, train

cfg = TrainConfig(model="${MODEL:-default}", steps=${STEPS}, batch_size=16, samples=8,
                  baseline="${BASELINE:-instance}", robots_choices=${ROBOTS:-(5, 10)},
                  single_random=${SINGLE_RANDOM:-0.5},
                  lr=1e-3, lr_final=0.1, val_every=100, ckpt_every=500, threads=${THREADS:-1})
print(train(cfg, Path("$OUT"), resume=${RESUME}, progress=True))
PY
