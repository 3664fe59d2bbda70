#!/usr/bin/env bash
# The paper's configuration trained the paper's way: batch-mean baseline over 512 routed
# allocations per step (64 instances x 8 samples), Adam lr 1e-4, depot curriculum. Resumable.
#
#   bash benchmarks/train_paper.sh [OUT_DIR]      # then: cp OUT_DIR/best.pt src/halo_vrp/weights/paper.pt
set -euo pipefail
OUT=${1:-runs/train_paper_512}
STEPS=${STEPS:-1500}
RESUME=False
[ -f "$OUT/checkpoint.pt" ] && RESUME=True
python - <<PY
from pathlib import Path
from halo_vrp.train import TrainConfig, train

cfg = TrainConfig(model="paper", steps=${STEPS}, batch_size=64, samples=8, baseline="batch",
                  normalise_advantage=False, lr=1e-4, lr_final=1.0, val_every=100,
                  ckpt_every=500, threads=${THREADS:-2})
print(train(cfg, Path("$OUT"), resume=${RESUME}, progress=True))
PY
