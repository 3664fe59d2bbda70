"""Weights side by side on generated dev instances (seeds 50000+): greedy, balance 12 / 24 rounds.

    python benchmarks/eval_weights.py c50,c100,u99m5,u100,pr100,c1000,u1000 A.pt,B.pt

Cases: ``c50`` n=50 m=10 centre (64), ``c100`` n=100 m=10 centre (64), ``u99m5`` / ``u99m3``
n=99 m=5 / m=3 one random depot (64 / 32), ``u100`` n=100 m=10 one random depot (32),
``pr100`` n=100 m=10 depot per robot (32), ``c1000`` / ``u1000`` n=1000 m=10 centre / one random
depot (8). The sweep runs on the same instances with the same numba router; no polish anywhere.
One thread.
"""

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from halo_vrp import generate  # noqa: E402
from halo_vrp.baselines.sweep import solve_sweep  # noqa: E402
from halo_vrp.model import load_model  # noqa: E402
from halo_vrp.policy import allocate  # noqa: E402
from halo_vrp.routing.numba_router import NumbaRouter  # noqa: E402

CASES = {
    "c50": (50, 10, "centre", 64),
    "c100": (100, 10, "centre", 64),
    "u99m5": (99, 5, "uniform", 64),
    "u99m3": (99, 3, "uniform", 32),
    "u100": (100, 10, "uniform", 32),
    "pr100": (100, 10, "per-robot", 32),
    "c1000": (1000, 10, "centre", 8),
    "u1000": (1000, 10, "uniform", 8),
}


def main() -> None:
    torch.set_num_threads(1)
    router = NumbaRouter()
    models = {p: load_model(p).eval() for p in sys.argv[2].split(",")}
    for key in sys.argv[1].split(","):
        n, m, depot, count = CASES[key]
        insts = [generate(n, m, seed=50000 + s, depot=depot) for s in range(count)]
        sweep = np.mean([solve_sweep(i, router=router).makespan() for i in insts])
        print(f"{key} sweep {sweep:.4f}", flush=True)
        for path, model in models.items():
            cells = [np.mean([allocate(model, i, router=router).makespan() for i in insts])]
            for rounds in (12, 24):
                cells.append(
                    np.mean(
                        [
                            allocate(
                                model, i, decode="balance", rounds=rounds, router=router
                            ).makespan()
                            for i in insts
                        ]
                    )
                )
            print(f"  {path}: greedy {cells[0]:.4f} bal12 {cells[1]:.4f} bal24 {cells[2]:.4f}")


if __name__ == "__main__":
    main()
