"""Fit and check the ``hull`` route-length estimate on routed allocations of generated instances.

    python benchmarks/fit_hull_estimate.py [OUT.md]

The load-feedback rounds need each robot's route length relative to its fleet's mean, from a
hard allocation and without a router. This routes allocations the rounds would visit and fits

    L_i = P_i + w sqrt(c_i A_i)

(``A_i``, ``P_i`` area and perimeter of the convex hull of robot ``i``'s ``c_i`` tasks and its
depot) by least squares on lengths divided by the instance's mean routed length, pooled over
all cases; :data:`halo_vrp.load_rounds.HULL_AREA_WEIGHT` is the rounded ``w``. Allocations: the
shipped trained network without rounds, prices moved by the *routed* lengths (40 rounds, gains
4 x 0.92^r; snapshots at rounds 0, 3, 10, 20, 40), so the sample does not depend on the
estimate being fitted. Seeds 70000+ (the dev instances are 50000+, the benchmarks none of these).
For each case: the standard deviation of (routed - estimated) relative length, and the
correlation of the two, for the ``own-set`` estimate, the perimeter alone and the fit.
"""

import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from halo_vrp import generate  # noqa: E402
from halo_vrp.load_rounds import (  # noqa: E402
    HULL_AREA_WEIGHT,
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
    "c1000": (1000, 10, "centre", 4),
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
    x = np.concatenate([f[:, :2] / v.mean() for rows in data.values() for v, f in rows])
    y = np.concatenate([v / v.mean() for rows in data.values() for v, f in rows])
    w, *_ = np.linalg.lstsq(x, y, rcond=None)
    fit = w[1] / w[0]
    estimates = {
        "own-set": lambda f: f[:, 2],
        "perimeter": lambda f: f[:, 0],
        f"P + {fit:.3f} sqrt(cA) (fit)": lambda f: f[:, 0] + fit * f[:, 1],
        f"P + {HULL_AREA_WEIGHT} sqrt(cA) (shipped)": (
            lambda f: f[:, 0] + HULL_AREA_WEIGHT * f[:, 1]
        ),
    }
    lines = [
        f"Pooled least squares: L = {w[0]:.4f} P + {w[1]:.4f} sqrt(cA), ratio {fit:.4f}.",
        "",
        "Error std of the relative length (routed - estimated) / correlation, per case:",
        "",
        "| estimate | " + " | ".join(CASES) + " |",
        "|---" * (len(CASES) + 1) + "|",
    ]
    for name, est in estimates.items():
        cells = []
        for rows in data.values():
            real = np.concatenate([relative(v) for v, f in rows])
            guess = np.concatenate([relative(est(f)) for v, f in rows])
            cells.append(f"{(real - guess).std():.4f} / {np.corrcoef(real, guess)[0, 1]:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    print("\n".join(lines))
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
