"""Greedy solve time of the shipped default model with and without its load-feedback rounds.

    python benchmarks/time_load_feedback.py [REPEATS]

Same generated instances (paper protocol: 10 robots at a centre depot, seeds 50000+; 20 at
n = 100, 6 at n = 1000), the two models interleaved instance by instance so machine noise hits
both alike; prints mean and median milliseconds of :func:`halo_vrp.policy.allocate` (network +
numba router) and the ratios to the network without rounds. ``shipped``: 60 rounds of the
``hull`` estimate keeping the best (compiled); ``linear``: the 3 rounds shipped before it (gain 2,
torch); ``own-set``: 12 rounds of the ``own-set`` estimate (gains 4 x 0.8^r, compiled; measured,
not shipped, see the README). One thread.
"""

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from halo_vrp import generate  # noqa: E402
from halo_vrp.model import load_default_model, with_load_feedback  # noqa: E402
from halo_vrp.policy import allocate  # noqa: E402
from halo_vrp.routing.numba_router import NumbaRouter  # noqa: E402


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    torch.set_num_threads(1)
    router = NumbaRouter()
    fed = load_default_model()
    plain = with_load_feedback(fed, 0, 0.0)
    linear = with_load_feedback(plain, 3, 2.0)
    own_set = with_load_feedback(plain, 12, 4.0, 0.8, "own-set")
    models = {"without": plain, "shipped": fed, "linear": linear, "own-set": own_set}
    for n, count in ((100, 20), (1000, 6)):
        insts = [generate(n, 10, seed=50000 + s, depot="centre") for s in range(count)]
        for model in models.values():  # warm-up (numba compilation, allocator caches)
            allocate(model, insts[0], router=router)
        times: dict[str, list[float]] = {k: [] for k in models}
        for _ in range(repeats):
            for inst in insts:
                for key, model in models.items():
                    t0 = time.perf_counter()
                    allocate(model, inst, router=router)
                    times[key].append(time.perf_counter() - t0)
        cells = [
            f"{k} {1e3 * np.mean(v):.1f} / {1e3 * np.median(v):.1f} ms" for k, v in times.items()
        ]
        base = np.median(times["without"])
        ratios = ", ".join(f"{k} {np.median(v) / base:.2f}" for k, v in times.items())
        print(f"n={n}: " + ", ".join(cells) + f" (mean / median); median ratios {ratios}")


if __name__ == "__main__":
    main()
