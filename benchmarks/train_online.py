"""Fine-tune the shipped default weights on the online planner's local views.

    python benchmarks/train_online.py runs/online [--steps 12000] [--lr 3e-4]

Starts from the shipped ``default`` weights (a step-0 checkpoint with a fresh Adam state in
OUT, then the ordinary resumable training loop: rerun the same line after a kill) and trains on
:func:`halo_vrp.train.views.sample_views` batches. The candidate is OUT/best.pt (best mean of
the centre-depot validation set and the fixed local views); it ships as ``weights/online.pt``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from halo_vrp.model import load_default_model
from halo_vrp.train import TrainConfig, train
from halo_vrp.train.trainer import _save_state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--steps", type=int, default=12000)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    cfg = TrainConfig(
        model="default",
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
        model = load_default_model()
        args.out.mkdir(parents=True, exist_ok=True)
        optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
        _save_state(ckpt, cfg, model, optimizer, 0, float("inf"), 0.0)
    t0 = time.perf_counter()
    print(train(cfg, args.out, resume=True), f"{time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
