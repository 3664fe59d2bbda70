"""Fine-tune the shipped default weights on the online planner's local views.

    python benchmarks/train_online.py runs/online [--steps 12000] [--lr 3e-4]

Starts from the shipped ``default`` weights (a step-0 checkpoint with a fresh Adam state in
OUT, then the ordinary resumable training loop: rerun the same line after a kill) and trains on
:func:`halo_vrp.train.views.sample_views` batches. The candidate is OUT/best.pt (best mean of
the centre-depot validation set and the fixed local views); it ships as ``weights/online.pt``.

The shipped ``online.pt`` was fine-tuned from the earlier default weights (equal-count anchors),
which are no longer shipped; to reproduce it, start from them:

    git show 62694d1:src/halo_vrp/weights/default.pt > /tmp/default_mass.pt
    python benchmarks/train_online.py runs/online --init /tmp/default_mass.pt
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from halo_vrp.model import ModelConfig, load_default_model, load_model
from halo_vrp.train import TrainConfig, train
from halo_vrp.train.trainer import _save_state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--steps", type=int, default=12000)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--init", type=Path, help="weights to start from (default: shipped default)")
    args = ap.parse_args()
    model = load_model(args.init) if args.init else load_default_model()
    preset = ModelConfig.named("default")
    # the run's architecture is the initial weights' (e.g. an older anchor mode)
    overrides = {k: v for k, v in vars(model.config).items() if getattr(preset, k) != v}
    cfg = TrainConfig(
        model="default",
        model_overrides=overrides,
        instances="local-views",
        steps=args.steps,
        batch_size=16,
        samples=8,
        baseline="instance",
        lr=args.lr,
        lr_final=0.1,
        val_every=100,
        ckpt_every=500,
        threads=args.threads,
    )
    ckpt = args.out / "checkpoint.pt"
    if not ckpt.is_file():
        args.out.mkdir(parents=True, exist_ok=True)
        optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
        _save_state(ckpt, cfg, model, optimizer, 0, float("inf"), 0.0)
    t0 = time.perf_counter()
    print(train(cfg, args.out, resume=True), f"{time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
