"""Greedy HALO vs the sweep construction on the seed paper protocol (centre depot, 10 robots).

Same instances, same numba router, no polish. Times are wall seconds per instance, one
instance at a time (allocation + routing for HALO).

    python benchmarks/eval_halo.py --weights src/halo_vrp/weights/default.pt --sizes 50 100 1000
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from halo_vrp import generate
from halo_vrp.model import load_default_model, load_model
from halo_vrp.policy import allocate
from halo_vrp.routing.numba_router import NumbaRouter


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, default=None)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 1000])
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--depot", default="centre")
    ap.add_argument("--count", type=int, nargs="+", default=None, help="instances per size")
    ap.add_argument("--samples", type=int, default=0, help="also best of K sampled")
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = load_model(args.weights) if args.weights else load_default_model()
    router = NumbaRouter()
    counts = args.count or [64 if n <= 100 else 16 for n in args.sizes]
    allocate(model, generate(20, args.robots), router=router)  # compile / warm up
    torch.set_num_threads(args.threads)  # after numba's OpenMP start, which resets it
    print(
        f"| n | m | depot | instances | HALO greedy | ms/inst | best-of-{args.samples} | "
        "sweep | sweep ms/inst | lower bound |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for n, count in zip(args.sizes, counts, strict=False):
        insts = [generate(n, args.robots, seed=s, depot=args.depot) for s in range(count)]
        t0 = time.perf_counter()
        greedy = [allocate(model, i, router=router).makespan() for i in insts]
        t_g = (time.perf_counter() - t0) / count
        best = ""
        if args.samples:
            best = np.mean(
                [
                    allocate(model, i, "sample", args.samples, router=router).makespan()
                    for i in insts
                ]
            )
            best = f"{best:.4f}"
        sweep, t_s = float("nan"), float("nan")
        if not args.no_sweep:
            from halo_vrp.baselines.sweep import solve_sweep

            t0 = time.perf_counter()
            sweep = np.mean([solve_sweep(i, router=router).makespan() for i in insts])
            t_s = (time.perf_counter() - t0) / count
        lb = np.mean([i.lower_bound() for i in insts])
        print(
            f"| {n} | {args.robots} | {args.depot} | {count} | {np.mean(greedy):.4f} | "
            f"{1000 * t_g:.1f} | {best} | {sweep:.4f} | {1000 * t_s:.1f} | {lb:.4f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
