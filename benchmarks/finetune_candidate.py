"""Fine-tune the shipped default weights with the random-single-depot / mixed-fleet curriculum.

    python benchmarks/finetune_candidate.py runs/cand_a --lr 3e-4 --steps 4000
    python benchmarks/finetune_candidate.py runs/cand_b --lr 1e-3 --steps 4000

Starts from ``--init`` (default: the shipped ``default`` weights) by writing a step-0 training
checkpoint (those weights, a fresh Adam state) into OUT and resuming it with
:func:`halo_vrp.train.train`, so the run is the ordinary training loop (deterministic for a
thread count, resumable: rerun the same line after a kill). The curriculum is complete from the
first step (``ramp_steps=1``): half the instances give every robot its own uniform depot, the
other half have one depot, ``--single-random`` of them uniform in the square and the rest at the
centre; every step draws its fleet size from ``--robots``. The candidate is OUT/best.pt (best
mean greedy makespan on the two fixed validation sets, centre and per-robot depots, m=10).
``--load-rounds R --load-price A [--load-decay q --load-estimate E --load-keep-best]`` adds R
load-feedback rounds (:class:`halo_vrp.model.ModelConfig`) to the network, round r starting as
the price
``A q^r (L_i / mean L - 1)`` (``A = 0``: step 0 is the initial network exactly).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from halo_vrp.model import LOAD_ESTIMATES, load_default_model, load_model, with_load_feedback
from halo_vrp.train import TrainConfig, train
from halo_vrp.train.trainer import _save_state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--init", type=Path, default=None, help="weights to start from")
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--lr-final", type=float, default=0.1)
    ap.add_argument("--single-random", type=float, default=0.5)
    ap.add_argument("--robots", type=int, nargs="+", default=[5, 10])
    ap.add_argument("--robot-credit", type=float, default=0.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--baseline", choices=("instance", "greedy"), default="instance")
    ap.add_argument(
        "--load-rounds", type=int, default=0, help="add load-feedback rounds (ModelConfig)"
    )
    ap.add_argument("--load-price", type=float, default=0.0, help="their initial gain")
    ap.add_argument("--load-decay", type=float, default=1.0, help="gain decay per round")
    ap.add_argument("--load-estimate", choices=LOAD_ESTIMATES, default="linear")
    ap.add_argument("--load-keep-best", action="store_true", help="hard estimates: best round")
    args = ap.parse_args()
    cfg = TrainConfig(
        model="default",
        model_overrides={
            "load_rounds": args.load_rounds,
            "load_price": args.load_price,
            "load_decay": args.load_decay if args.load_rounds else 1.0,
            "load_estimate": args.load_estimate if args.load_rounds else "linear",
            "load_keep_best": args.load_keep_best and args.load_rounds > 0,
        },
        steps=args.steps,
        batch_size=16,
        samples=8,
        baseline=args.baseline,
        lr=args.lr,
        lr_final=args.lr_final,
        val_every=100,
        ckpt_every=500,
        threads=args.threads,
        ramp_steps=1,
        single_random=args.single_random,
        robots_choices=tuple(args.robots),
        robot_credit=args.robot_credit,
    )
    ckpt = args.out / "checkpoint.pt"
    if not ckpt.is_file():
        init = load_model(args.init) if args.init else load_default_model()
        model = with_load_feedback(
            init,
            args.load_rounds,
            args.load_price,
            args.load_decay,
            args.load_estimate,
            args.load_keep_best,
        )
        if model.config != cfg.model_config:
            raise SystemExit(f"{args.init or 'default'} is not a {cfg.model} network")
        args.out.mkdir(parents=True, exist_ok=True)
        optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
        _save_state(ckpt, cfg, model, optimizer, 0, float("inf"), 0.0)
    t0 = time.perf_counter()
    print(train(cfg, args.out, resume=True), f"{time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
