"""Fit and check the ``hull`` route-length estimate on routed allocations of generated instances.

    python benchmarks/fit_hull_estimate.py [OUT.md]

The load-feedback rounds need each robot's route length relative to its fleet's mean, from a
hard allocation and without a router. This routes allocations the rounds would visit and, with
``A_i``, ``P_i`` the area and perimeter of the convex hull of robot ``i``'s ``c_i`` tasks and its
depot, fits the one weight ``w`` of two forms,

    additive:   L_i = P_i + w sqrt(c_i A_i)
    shipped:    L_i = sqrt(P_i^2 + w c_i A_i)      (w = HULL_BHH^2 = 0.7124^2 = 0.5075)

minimising the mean over cases of the squared error of the relative length ``L_i / mean L - 1``
(so that the many-robot cases do not outweigh the others). The shipped form takes the
Beardwood-Halton-Hammersley constant itself; the fit says how close the data put it. Allocations:
the shipped trained network without rounds, prices moved by the *routed* lengths (40 rounds,
gains 4 x 0.92^r; snapshots at rounds 0, 3, 10, 20, 40), so the sample does not depend on the
estimate being fitted. Seeds 70000+ (the dev instances are 50000+, the benchmarks none of these).
For each case: the standard deviation of (routed - estimated) relative length and the
correlation of the two, for ``own-set``, the perimeter alone, both fits and the shipped weight.
"""

import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from scipy.optimize import minimize_scalar  # noqa: E402

from halo_vrp import generate  # noqa: E402
from halo_vrp.load_rounds import (  # noqa: E402
    HULL_BHH,
    OWN_SET_K,
    hull_area_perimeter,
    own_set_load,
)
from halo_vrp.model import load_default_model, with_load_feedback  # noqa: E402
from halo_vrp.policy import offline_log_probs  # noqa: E402
from halo_vrp.routing import NumbaRouter, route_allocation  # noqa: E402

# name: (tasks, robots, depot, instances)
CASES = {
    "u99m5": (99, 5, "uniform", 48),
    "u99m3": (99, 3, "uniform", 32),
    "u50m5": (50, 5, "uniform", 32),
    "c50": (50, 10, "centre", 32),
    "c100": (100, 10, "centre", 32),
    "pr100": (100, 10, "per-robot", 32),
    "u200m10": (200, 10, "uniform", 16),
    "u500": (500, 10, "uniform", 6),
    "c1000": (1000, 10, "centre", 4),
    "u1000": (1000, 10, "uniform", 6),
    "pr1000": (1000, 10, "per-robot", 4),
    "c1000m50": (1000, 50, "centre", 3),
}
SNAPSHOTS = (0, 3, 10, 20, 40)


def robot_features(tasks, depots, assign) -> np.ndarray:
    """(M, 3): hull perimeter, ``sqrt(c A)`` and the ``own-set`` estimate of every robot."""
    n, m = len(tasks), len(depots)
    d = np.linalg.norm(tasks[:, None] - tasks[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    nbr = np.argsort(d, 1)[:, : min(OWN_SET_K, n - 1)]
    own = np.zeros(m)
    dist = np.linalg.norm(tasks[:, None] - depots[None], axis=-1)
    own_set_load(assign, nbr, np.take_along_axis(d, nbr, 1), dist, np.ones(n, bool), own)
    rows = []
    for i in range(m):
        pts = np.vstack([tasks[assign == i], depots[i : i + 1]])
        area, perimeter = hull_area_perimeter(pts[:, 0].copy(), pts[:, 1].copy())
        rows.append([perimeter, np.sqrt((assign == i).sum() * area), own[i]])
    return np.array(rows)


def sample(key, router, net) -> list[tuple[np.ndarray, np.ndarray]]:
    """(routed lengths (M,), features (M, 3)) of the snapshots of one case's instances."""
    n, m, depot, count = CASES[key]
    out = []
    for s in range(count):
        inst = generate(n, m, seed=70000 + s, depot=depot)
        tasks, starts = np.asarray(inst.tasks, float), np.asarray(inst.robot_starts, float)
        depots = np.asarray(inst.robot_depots, float)
        with torch.no_grad():
            logp = offline_log_probs(net, tasks[None], starts[None], depots[None])[0].numpy()
        price = np.zeros(m)
        for r in range(max(SNAPSHOTS) + 1):
            assign = (logp - price).argmax(-1)
            length = route_allocation(router, tasks[None], assign[None], starts[None], depots[None])
            length = length[0][0]
            if r in SNAPSHOTS:
                out.append((length, robot_features(tasks, depots, assign)))
            price += 4 * 0.92**r * (length / length.mean() - 1)
    return out


def relative(v: np.ndarray) -> np.ndarray:
    return v / max(v.mean(), 1e-12) - 1


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    torch.set_num_threads(1)
    router = NumbaRouter()
    net = with_load_feedback(load_default_model(), 0, 0.0)
    data = {key: sample(key, router, net) for key in CASES}

    def error(est, rows) -> tuple[float, float]:
        real = np.concatenate([relative(v) for v, f in rows])
        guess = np.concatenate([relative(est(f)) for v, f in rows])
        return (real - guess).std(), np.corrcoef(real, guess)[0, 1]

    forms = {
        "additive": lambda w: lambda f: f[:, 0] + w * f[:, 1],
        "shipped": lambda w: lambda f: np.sqrt(f[:, 0] ** 2 + w * f[:, 1] ** 2),
    }
    fits = {}
    for name, form in forms.items():

        def cost(w, form=form):
            return np.mean([error(form(w), r)[0] ** 2 for r in data.values()])

        fits[name] = minimize_scalar(cost, bounds=(0.01, 5.0), method="bounded").x
    estimates = {
        "own-set": lambda f: f[:, 2],
        "perimeter P": lambda f: f[:, 0],
        f"P + {fits['additive']:.3f} sqrt(cA) (additive, fit)": forms["additive"](fits["additive"]),
        f"sqrt(P^2 + {fits['shipped']:.3f} cA) (fit)": forms["shipped"](fits["shipped"]),
        f"sqrt(P^2 + {HULL_BHH}^2 cA) (shipped)": forms["shipped"](HULL_BHH**2),
    }
    lines = [
        f"Fits: additive w = {fits['additive']:.4f}; sqrt(P^2 + w cA) w = {fits['shipped']:.4f}"
        f" = {np.sqrt(fits['shipped']):.4f}^2 (shipped: the BHH constant {HULL_BHH}^2).",
        "",
        "Error std of the relative length (routed - estimated) / correlation, per case:",
        "",
        "| estimate | " + " | ".join(CASES) + " |",
        "|---" * (len(CASES) + 1) + "|",
    ]
    for name, est in estimates.items():
        cells = [f"{e:.4f} / {c:.2f}" for e, c in (error(est, r) for r in data.values())]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    print("\n".join(lines))
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
