"""``halo train``: a HALO allocator by one of the shipped weights' recipes."""

from __future__ import annotations

import argparse

from halo_vrp.cli.args import output_dir, positive_int

# halo_vrp.train.RECIPES and halo_vrp.train.reinforce.BASELINES, spelt out to keep torch out of
# `halo --help` (a test checks that they agree)
TRAIN_RECIPES = ("default", "paper", "online-base", "online")
TRAIN_BASELINES = ("instance", "batch")


def add_commands(sub) -> None:
    """The train command's parser."""
    p = sub.add_parser("train", help="train a HALO allocator (REINFORCE + depot curriculum)")
    p.add_argument(
        "--config",
        choices=TRAIN_RECIPES,
        default="default",
        help="the recipe of the shipped weights of that name (its steps, schedule, fleets)",
    )
    p.add_argument("--steps", type=positive_int)
    p.add_argument("--batch-size", type=positive_int, help="instances per step")
    p.add_argument("--samples", type=positive_int, help="allocations sampled per instance")
    p.add_argument("--threads", type=positive_int, help="torch and numba threads")
    p.add_argument(
        "--baseline",
        choices=TRAIN_BASELINES,
        help="REINFORCE baseline: instance (mean of the instance's samples) or batch",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="a seconds-long run (CI, smoke tests)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    p.add_argument(
        "--device",
        choices=("cpu", "cuda"),
        help="where the network runs (default: cuda when available, else cpu); under torchrun "
        "each rank uses cuda:LOCAL_RANK with nccl, or the CPU with gloo",
    )
    p.add_argument("--output-dir", required=True)
    p.set_defaults(func=_cmd_train)


def _cmd_train(args: argparse.Namespace) -> None:
    from halo_vrp.train import TrainConfig, train
    from halo_vrp.train.distributed import process_group

    overrides = {"seed": args.seed}
    for key in ("steps", "batch_size", "samples", "threads", "baseline"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    make = TrainConfig.quick if args.quick else TrainConfig.named
    config = make(args.config, **overrides)
    # under torchrun: one rank of a data-parallel run (rank 0 shows progress and prints)
    with process_group(args.device) as place:
        final = train(
            config,
            output_dir(args.output_dir),
            resume=args.resume,
            progress=True,
            device=args.device,
        )
        if place.is_main:
            best = final.parent / "best.pt"
            print(f"weights: {best} (the best validation, the file that ships), {final} (the last)")
