"""Load estimates and price schedules of the load-feedback rounds, greedy decoding, dev instances.

    python benchmarks/load_estimate_study.py [OUT.md]

Why: greedy decoding of the network misses the seed-3333 n=100 m=5 bar (2.35). Its mean
route is the sweep's, but its longest route sits ~8 % above the mean (the sweep: ~4 %), so this
asks whether a better estimate of a robot's route length, or prices that converge further, let
the rounds even the routes out. Every row is the shipped trained weights with the rounds of
:class:`halo_vrp.model.ModelConfig` replaced by one variant. Loads per robot ``i`` with
probabilities ``P_ji`` (B, N, M):

- ``linear`` (shipped): ``sum_j P_ji (s_j + 2 (M / N) d_ji)``, ``s_j`` the
  mean distance of task ``j`` to its two nearest tasks, ``d_ji`` its distance from robot ``i``;
- ``farthest``: ``sum_j P_ji s_j + 2 E[max_j d_ji]``, the expected farthest task when each task
  joins robot ``i`` independently with probability ``P_ji`` (out to it and back);
- ``blend``: half the radial terms of the two;
- ``own-set`` (benchmarked, not shipped): on the hard (argmax) allocation, the mean distance of
  each task to its two nearest tasks *of the same robot* plus ``0.73 x 2 max_j d_ji`` (the
  weights of a least-squares fit of routed lengths, seeds 70000+: r = 0.79 against 0.45 for
  ``linear``);
- ``hull`` (shipped since session 14): on the hard allocation, the perimeter of the convex hull
  of the robot's tasks and depot plus ``0.36 sqrt(c A)`` (``benchmarks/fit_hull_estimate.py``).

``linear``, ``own-set`` and ``hull`` run the library's code (``ModelConfig.load_estimate``); the
others, and any temperature, run :class:`StudyNet`, which the script first checks against the
library's ``linear`` rounds.

Schedules: ``R x a`` rounds at gain ``a``; ``R x a * q`` gains ``a q^r`` (decaying, so that
more rounds converge instead of oscillating); ``T`` a softmax temperature; ``best``: the prices
of the round whose estimated longest route is shortest (``load_keep_best``), not the last.
Instances: generated, seeds 50000+ (never the benchmark sets), ``u99m5`` n=99 m=5 one random
depot (512), ``c100`` n=100 m=10 centre (128), ``u99m3`` m=3 one random depot (128), ``pr100``
a depot per robot (128), ``c1000`` / ``u1000`` n=1000 m=10 centre / one random depot (16). Same
numba router, no polish. ``max/mean`` is the mean over ``u99m5`` of the longest route over the
mean route.
"""

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from eval_weights import CASES as DEV_CASES  # noqa: E402  (a sibling script)

from halo_vrp import generate  # noqa: E402
from halo_vrp.baselines.sweep import solve_sweep  # noqa: E402
from halo_vrp.model import (  # noqa: E402
    LOAD_ESTIMATES,
    HaloNet,
    load_default_model,
    with_load_feedback,
)
from halo_vrp.policy import allocate, offline_log_probs  # noqa: E402
from halo_vrp.routing.numba_router import NumbaRouter  # noqa: E402

# the dev cases of eval_weights.py, more instances of each (greedy is cheap)
COUNTS = {"u99m5": 512, "c100": 128, "u99m3": 128, "pr100": 128, "c1000": 16, "u1000": 16}
CASES = {key: (*DEV_CASES[key][:3], count) for key, count in COUNTS.items()}
# name: (estimate, rounds, gain, decay, temperature[, keep_best])
VARIANTS = {
    "no rounds": (None, 0, 0.0, 1.0, 1.0),
    "linear 3 x 2 (shipped before)": ("linear", 3, 2.0, 1.0, 1.0),
    "linear 3 x 2, T 0.5": ("linear", 3, 2.0, 1.0, 0.5),
    "linear 3 x 5": ("linear", 3, 5.0, 1.0, 1.0),
    "linear 12 x 4 * 0.8": ("linear", 12, 4.0, 0.8, 1.0),
    "farthest 3 x 3": ("farthest", 3, 3.0, 1.0, 1.0),
    "blend 3 x 3": ("blend", 3, 3.0, 1.0, 1.0),
    "own-set 3 x 2": ("own-set", 3, 2.0, 1.0, 1.0),
    "own-set 6 x 4 * 0.8": ("own-set", 6, 4.0, 0.8, 1.0),
    "own-set 12 x 4 * 0.8 (offline_ownset)": ("own-set", 12, 4.0, 0.8, 1.0),
    "own-set 12 x 3 * 0.85": ("own-set", 12, 3.0, 0.85, 1.0),
    "own-set 20 x 4 * 0.85": ("own-set", 20, 4.0, 0.85, 1.0),
    "own-set 60 x 4 * 0.95, best": ("own-set", 60, 4.0, 0.95, 1.0, True),
    "hull 12 x 4 * 0.8": ("hull", 12, 4.0, 0.8, 1.0),
    "hull 60 x 4 * 0.95": ("hull", 60, 4.0, 0.95, 1.0),
    "hull 12 x 4 * 0.8, best": ("hull", 12, 4.0, 0.8, 1.0, True),
    "hull 60 x 4 * 0.95, best (shipped)": ("hull", 60, 4.0, 0.95, 1.0, True),
}


def expected_farthest(dist: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """``E[max_j d_ji x_ji]`` (B, M) for independent ``x_ji ~ Bernoulli(P_ji)``; both (B, N, M).

    Sorted far to near, task ``j`` is the farthest when it joins and no farther one does.
    """
    d, idx = dist.sort(1, descending=True)
    q = p.gather(1, idx)
    none_farther = torch.cumprod(1 - q, 1)
    none_farther = torch.cat([torch.ones_like(q[:, :1]), none_farther[:, :-1]], 1)
    return (d * q * none_farther).sum(1)


class StudyNet(HaloNet):
    """The network with the ``farthest`` / ``blend`` estimates or a softmax temperature."""

    estimate = "linear"
    temperature = 1.0

    def _load_feedback(self, g, u, view, spacing, near):
        rmask = g.robot_mask
        m_real = rmask.sum(1).clamp(min=1).to(u.dtype)[:, None]
        n_real = g.task_mask.sum(1).clamp(min=1).to(u.dtype)[:, None]
        dist = (g.task_xy[:, :, None] - g.robot_xy[:, None]).norm(dim=-1)  # (B, N, M)
        for gain, mlp in zip(self.price_gain, self.prices, strict=True):
            p = torch.softmax(u.masked_fill(~view, -1e9) / self.temperature, dim=-1) * view
            local = (p * spacing[..., None]).sum(1)
            radial = (p * 2 * (m_real / n_real)[..., None] * dist).sum(1)
            if self.estimate == "linear":
                load = local + radial
            elif self.estimate == "farthest":
                load = local + 2 * expected_farthest(dist, p)
            else:  # blend
                load = local + 0.5 * radial + expected_farthest(dist, p)
            mean = (load * rmask).sum(1, keepdim=True) / m_real
            share = p.sum(1) * m_real / n_real - 1
            x = torch.stack([load / mean.clamp(min=1e-9) - 1, share], -1) * rmask[..., None]
            u = u - (gain * x[..., 0] + mlp(x)[..., 0])[:, None, :]
        return u


def variant(base: HaloNet, estimate, rounds, gain, decay, temperature, best=False) -> HaloNet:
    own = estimate in LOAD_ESTIMATES
    fed = with_load_feedback(base, rounds, gain, decay, estimate if own else "linear", best)
    if not rounds or (own and temperature == 1.0):
        return fed
    net = StudyNet(fed.config)
    net.load_state_dict(fed.state_dict(), strict=True)
    net.estimate, net.temperature = estimate, temperature
    with torch.no_grad():
        net.price_gain.copy_(gain * decay ** torch.arange(rounds, dtype=torch.float32))
    return net.eval()


def check_linear(library: HaloNet, study: HaloNet, inst) -> None:
    """Stop unless :class:`StudyNet`'s ``linear`` rounds give the library's ``log P``."""
    args = (inst.tasks[None], inst.robot_starts[None], inst.robot_depots[None])
    with torch.no_grad():
        a, b = offline_log_probs(library, *args), offline_log_probs(study.eval(), *args)
    if not torch.allclose(a, b, atol=1e-5):
        raise SystemExit("StudyNet's linear rounds differ from the library's")


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    torch.set_num_threads(1)
    router = NumbaRouter()
    base = with_load_feedback(load_default_model(), 0, 0.0)
    insts = {
        k: [generate(n, m, seed=50000 + s, depot=dep) for s in range(c)]
        for k, (n, m, dep, c) in CASES.items()
    }
    library = variant(base, *VARIANTS["linear 3 x 2 (shipped before)"])
    study = StudyNet(library.config)
    study.load_state_dict(library.state_dict())
    check_linear(library, study, insts["u99m5"][0])
    head = "| variant | " + " | ".join(CASES) + " | max/mean u99m5 | s |"
    lines = [head, "|---" * (len(CASES) + 3) + "|"]
    sweep = [np.mean([solve_sweep(i, router=router).makespan() for i in v]) for v in insts.values()]
    lines.append("| sweep | " + " | ".join(f"{v:.4f}" for v in sweep) + " | | |")
    print(lines[-1], flush=True)
    for name, spec in VARIANTS.items():
        model = variant(base, *spec)
        t0 = time.perf_counter()
        cells, ratio = [], 0.0
        for key, group in insts.items():
            sols = [allocate(model, i, router=router) for i in group]
            cells.append(np.mean([s.makespan() for s in sols]))
            if key == "u99m5":
                lengths = [np.asarray(s.route_lengths()) for s in sols]
                ratio = np.mean([v.max() / v.mean() for v in lengths])
        wall = time.perf_counter() - t0
        row = " | ".join(f"{v:.4f}" for v in cells)
        lines.append(f"| {name} | {row} | {ratio:.4f} | {wall:.0f} |")
        print(lines[-1], flush=True)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
