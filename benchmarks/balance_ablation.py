"""What the network adds under balanced decoding: shipped weights vs the angular prior alone.

    python benchmarks/balance_ablation.py > benchmarks/results/balance_ablation.md

Same generated instances (``generate(n, m, seed=s, depot=D)``, seeds 0.. or 50000.. for the
m = 5 set), same numba router, no polish. "prior alone" is the shipped network with its learned
compatibility terms set to zero (``W_q``, ``W_k`` and the pair MLP's output layer), so its
scores are the learned angular prior only: every task to the robot of the nearest mass anchor,
an equal-count sweep. Balanced decoding then moves the borders of either by the same prices.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch

from halo_vrp import generate
from halo_vrp.baselines.sweep import solve_sweep
from halo_vrp.model import load_default_model
from halo_vrp.policy import allocate
from halo_vrp.routing.numba_router import NumbaRouter

SETTINGS = [
    ("n=100 m=10 centre", 100, 10, "centre", 64, 0),
    ("n=99 m=5 uniform depot", 99, 5, "uniform", 64, 50000),
    ("n=100 m=10 per-robot", 100, 10, "per-robot", 32, 0),
    ("n=1000 m=10 centre", 1000, 10, "centre", 8, 0),
]


def prior_alone(model):
    """A copy of ``model`` whose learned compatibility terms are exactly zero."""
    net = copy.deepcopy(model)
    with torch.no_grad():
        net.w_q.weight.zero_()
        net.w_k.weight.zero_()
        if net.pair is not None:
            net.pair[-1].weight.zero_()
            net.pair[-1].bias.zero_()
    return net


def main() -> None:
    torch.set_num_threads(1)
    router = NumbaRouter()
    shipped = load_default_model()
    models = {"shipped": shipped, "prior alone": prior_alone(shipped)}
    allocate(shipped, generate(20, 3), router=router)  # compile
    head = ["setting", "inst", "sweep"]
    for name in models:
        head += [f"{name} greedy", f"{name} balance"]
    print("| " + " | ".join(head) + " |")
    print("| " + " | ".join("---" for _ in head) + " |", flush=True)
    for label, n, m, depot, count, first in SETTINGS:
        insts = [generate(n, m, seed=first + s, depot=depot) for s in range(count)]
        cells = [label, str(count)]
        cells.append(f"{np.mean([solve_sweep(i, router=router).makespan() for i in insts]):.4f}")
        for model in models.values():
            for decode in ("greedy", "balance"):
                t0 = time.perf_counter()
                ms = [allocate(model, i, decode=decode, router=router).makespan() for i in insts]
                dt = (time.perf_counter() - t0) / count
                cells.append(f"{np.mean(ms):.4f} ({dt:.2f}s)")
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
