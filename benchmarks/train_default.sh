#!/usr/bin/env bash
# Reproduce the shipped weights src/halo_vrp/weights/default.pt (and paper.pt with MODEL=paper).
#
#   bash benchmarks/train_default.sh [OUT_DIR]        # resumable: rerun the same line after a kill
#
# The run is deterministic for a given thread count (same seed, same curve). It trains the
# network without load feedback (the rounds have no weights worth training: fine-tuning them
# measured worse, see the README); the shipped default model is OUT_DIR/default.pt, the run's
# best.pt (best mean greedy makespan on the two fixed validation sets) with the preset's
# load-feedback rounds added (halo_vrp.model.with_load_feedback). MODEL=paper: OUT_DIR/best.pt.
set -euo pipefail
OUT=${1:-runs/train_${MODEL:-default}}
STEPS=${STEPS:-28000}
RESUME=False
[ -f "$OUT/checkpoint.pt" ] && RESUME=True
python - <<PY
from pathlib import Path
from halo_vrp.model import ModelConfig, load_model, save_model, with_load_feedback
from halo_vrp.train import TrainConfig, train

name = "${MODEL:-default}"
preset = ModelConfig.named(name)
plain = {"load_rounds": 0, "load_price": 0.0, "load_estimate": "linear", "load_decay": 1.0,
         "load_keep_best": False}
plain = plain if preset.load_rounds else {}
cfg = TrainConfig(model=name, model_overrides=plain, steps=${STEPS}, batch_size=16, samples=8,
                  baseline="${BASELINE:-instance}", robots_choices=${ROBOTS:-(5, 10)},
                  single_random=${SINGLE_RANDOM:-0.5},
                  lr=1e-3, lr_final=0.1, val_every=100, ckpt_every=500, threads=${THREADS:-1})
print(train(cfg, Path("$OUT"), resume=${RESUME}, progress=True))
if plain:
    best = load_model(Path("$OUT") / "best.pt")
    fed = with_load_feedback(best, preset.load_rounds, preset.load_price, preset.load_decay,
                             preset.load_estimate, preset.load_keep_best)
    print(save_model(fed, Path("$OUT") / "default.pt"))
PY
