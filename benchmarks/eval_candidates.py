"""HALO candidates vs the shipped default vs the sweep: the same instances, router and decode.

    python benchmarks/eval_candidates.py --weights runs/cand_a/best.pt runs/cand_b/best.pt \
        --json runs/eval_candidates.json > runs/eval_candidates.md

Settings (mean makespan; greedy and best of ``--samples`` sampled allocations with the greedy
one, seed 0; default numba router, no polish): ``generate(n, m, seed=s, depot=D)`` for
s = 0..count-1 with n=50/100/1000 centre depot, n=100/1000 one depot per robot and n=100 one
uniform depot (m=10), and n=99 m=5 uniform depot (generated, seeds 50000+); then the shared
seed-3333 set (``mtsp100.npz``: 99 tasks, one random depot, m=5). The sweep is
``solve_sweep`` (8 rotations, 3 rebalancing passes) with the same router.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from halo_vrp import generate
from halo_vrp.baselines.sweep import solve_sweep
from halo_vrp.io import read_npz
from halo_vrp.model import load_default_model, load_model
from halo_vrp.policy import allocate
from halo_vrp.routing.numba_router import NumbaRouter

SEED3333 = Path("/work/shared/benchmarks/eqt_seed3333/mtsp100.npz")


def settings(scale: float):
    def gen(n, m, depot, count, first=0):
        count = max(1, int(round(count * scale)))
        return [generate(n, m, seed=first + s, depot=depot) for s in range(count)]

    yield "n=50 m=10 centre", lambda: gen(50, 10, "centre", 64)
    yield "n=100 m=10 centre", lambda: gen(100, 10, "centre", 64)
    yield "n=1000 m=10 centre", lambda: gen(1000, 10, "centre", 16)
    yield "n=100 m=10 per-robot", lambda: gen(100, 10, "per-robot", 64)
    yield "n=1000 m=10 per-robot", lambda: gen(1000, 10, "per-robot", 16)
    yield "n=100 m=10 uniform", lambda: gen(100, 10, "uniform", 64)
    yield "n=99 m=5 uniform (generated)", lambda: gen(99, 5, "uniform", 64, first=50000)
    if SEED3333.is_file():
        yield "seed-3333 n=99 m=5", lambda: read_npz(SEED3333, 5)[: max(1, int(100 * scale))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, nargs="*", default=[], help="candidates")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--scale", type=float, default=1.0, help="fraction of the instances")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    models = {"shipped default": load_default_model()}
    for path in args.weights:
        models[str(path)] = load_model(path)
    router = NumbaRouter()
    for model in models.values():
        allocate(model, generate(20, 5), router=router)  # compile / warm up
    torch.set_num_threads(args.threads)  # after numba's OpenMP start, which resets it
    k = args.samples
    head = ["setting", "inst", "lower bound", "sweep"]
    for name in models:
        head += [f"{name} greedy", f"best-of-{k}"]
    print("| " + " | ".join(head) + " |")
    print("| " + " | ".join("---" for _ in head) + " |", flush=True)
    results = []
    for label, make in settings(args.scale):
        insts = make()
        row = {"setting": label, "instances": len(insts)}
        row["lower_bound"] = float(np.mean([i.lower_bound() for i in insts]))
        t0 = time.perf_counter()
        row["sweep"] = float(np.mean([solve_sweep(i, router=router).makespan() for i in insts]))
        row["sweep_ms"] = 1000 * (time.perf_counter() - t0) / len(insts)
        for name, model in models.items():
            t0 = time.perf_counter()
            greedy = np.mean([allocate(model, i, router=router).makespan() for i in insts])
            t_g = 1000 * (time.perf_counter() - t0) / len(insts)
            best = np.mean(
                [allocate(model, i, "sample", k, router=router).makespan() for i in insts]
            )
            row[name] = {"greedy": float(greedy), f"best{k}": float(best), "greedy_ms": t_g}
        results.append(row)
        cells = [label, str(len(insts)), f"{row['lower_bound']:.4f}", f"{row['sweep']:.4f}"]
        for name in models:
            cells += [f"{row[name]['greedy']:.4f}", f"{row[name][f'best{k}']:.4f}"]
        print("| " + " | ".join(cells) + " |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
