"""Load estimates and price schedules of the load-feedback rounds, greedy decoding, dev instances.

    python benchmarks/load_estimate_study.py [OUT.md]

Why: greedy decoding of the shipped network misses the seed-3333 n=100 m=5 bar (2.35). Its mean
route is the sweep's, but its longest route sits ~8 % above the mean (the sweep: ~4 %), so this
asks whether a better estimate of a robot's route length, or prices that converge further, let
the rounds even the routes out. Every row is the shipped trained weights with the rounds of
:class:`halo_vrp.model.ModelConfig` replaced by one variant (:class:`StudyNet`); ``shipped`` is
the default model as it ships. Loads per robot ``i`` with probabilities ``P_ji`` (B, N, M):

- ``linear`` (shipped): ``sum_j P_ji (s_j + 2 (M / N) d_ji)``, ``s_j`` the mean distance of
  task ``j`` to its two nearest tasks, ``d_ji`` its distance from robot ``i``;
- ``farthest``: ``sum_j P_ji s_j + 2 E[max_j d_ji]``, the expected farthest task when each task
  joins robot ``i`` independently with probability ``P_ji`` (out to it and back);
- ``blend``: half the radial terms of the two;
- ``own-set``: on the hard (argmax) allocation, the mean distance of each task to its two
  nearest tasks *of the same robot* plus ``0.73 x 2 max_j d_ji`` (the weights of a least-squares
  fit of routed lengths, seeds 70000+, where it predicts a robot's relative route length best:
  r = 0.79 against 0.45 for ``linear``).

Schedules: ``R x a`` rounds at gain ``a``; ``R x a * q`` gains ``a q^r`` (decaying, so that
more rounds converge instead of oscillating); ``T`` a softmax temperature. Instances: generated,
seeds 50000+ (never the benchmark sets), ``u99m5`` n=99 m=5 one random depot (512), ``c100``
n=100 m=10 centre (128), ``u99m3`` m=3 one random depot (128), ``pr100`` a depot per robot
(128), ``c1000`` / ``u1000`` n=1000 m=10 centre / one random depot (16). Same numba router, no
polish. ``max/mean`` is the mean over ``u99m5`` of the longest route over the mean route.
"""

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from halo_vrp import generate  # noqa: E402
from halo_vrp.baselines.sweep import solve_sweep  # noqa: E402
from halo_vrp.model import HaloNet, load_default_model, with_load_feedback  # noqa: E402
from halo_vrp.policy import allocate, offline_log_probs  # noqa: E402
from halo_vrp.routing.numba_router import NumbaRouter  # noqa: E402

CASES = {
    "u99m5": (99, 5, "uniform", 512),
    "c100": (100, 10, "centre", 128),
    "u99m3": (99, 3, "uniform", 128),
    "pr100": (100, 10, "per-robot", 128),
    "c1000": (1000, 10, "centre", 16),
    "u1000": (1000, 10, "uniform", 16),
}
# name: (estimate, rounds, gain, decay, temperature)
VARIANTS = {
    "no rounds": (None, 0, 0.0, 1.0, 1.0),
    "shipped: linear 3 x 2": ("linear", 3, 2.0, 1.0, 1.0),
    "linear 3 x 2, T 0.5": ("linear", 3, 2.0, 1.0, 0.5),
    "linear 3 x 5": ("linear", 3, 5.0, 1.0, 1.0),
    "linear 12 x 4 * 0.8": ("linear", 12, 4.0, 0.8, 1.0),
    "farthest 3 x 3": ("farthest", 3, 3.0, 1.0, 1.0),
    "blend 3 x 3": ("blend", 3, 3.0, 1.0, 1.0),
    "own-set 12 x 4 * 0.8": ("own-set", 12, 4.0, 0.8, 1.0),
}
OWN_SET_MAX = 0.73  # weight of 2 max d against the own-set spacing (least squares, see above)


def expected_farthest(dist: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """``E[max_j d_ji x_ji]`` (B, M) for independent ``x_ji ~ Bernoulli(P_ji)``; both (B, N, M).

    Sorted far to near, task ``j`` is the farthest when it joins and no farther one does.
    """
    d, idx = dist.sort(1, descending=True)
    q = p.gather(1, idx)
    none_farther = torch.cumprod(1 - q, 1)
    none_farther = torch.cat([torch.ones_like(q[:, :1]), none_farther[:, :-1]], 1)
    return (d * q * none_farther).sum(1)


def own_set_spacing(g, hard: torch.Tensor) -> torch.Tensor:
    """Mean distance of each task to its two nearest tasks of its own robot, (B, N, M) masked.

    ``hard`` (B, N, M) one-hot allocation. A task with fewer than two same-robot tasks among its
    16 nearest gets the 16th distance in their place.
    """
    tm = g.task_mask
    n = tm.shape[1]
    far = ~(tm[:, None, :] & tm[:, :, None]) | torch.eye(n, dtype=torch.bool)[None]
    d = torch.cdist(g.task_xy, g.task_xy).masked_fill(far, torch.inf)
    dk, ik = d.topk(min(16, n - 1), dim=-1, largest=False)  # (B, N, k)
    dk = torch.where(dk.isfinite(), dk, 0.0)
    same = hard.argmax(-1)  # (B, N)
    mine = torch.gather(same[:, None].expand(-1, n, -1), 2, ik) == same[..., None]  # (B, N, k)
    rank = mine.cumsum(-1)
    first = torch.where(mine & (rank <= 2), dk, 0.0).sum(-1)
    missing = (2 - rank[..., -1]).clamp(min=0)
    return ((first + missing * dk[..., -1]) / 2)[..., None] * hard


class StudyNet(HaloNet):
    """The shipped network with another load estimate / price schedule in its rounds."""

    estimate = "linear"
    temperature = 1.0

    def _load_feedback(self, g, u, view, spacing):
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
            elif self.estimate == "blend":
                load = local + 0.5 * radial + expected_farthest(dist, p)
            else:  # own-set, on the hard allocation
                hard = torch.nn.functional.one_hot(p.argmax(-1), p.shape[-1]).to(p.dtype)
                hard = hard * g.task_mask[..., None]
                load = own_set_spacing(g, hard).sum(1) + OWN_SET_MAX * 2 * (hard * dist).amax(1)
            mean = (load * rmask).sum(1, keepdim=True) / m_real
            share = p.sum(1) * m_real / n_real - 1
            x = torch.stack([load / mean.clamp(min=1e-9) - 1, share], -1) * rmask[..., None]
            u = u - (gain * x[..., 0] + mlp(x)[..., 0])[:, None, :]
        return u


def variant(base: HaloNet, estimate, rounds, gain, decay, temperature) -> HaloNet:
    fed = with_load_feedback(base, rounds, gain)
    if not rounds:
        return fed
    net = StudyNet(fed.config)
    net.load_state_dict(fed.state_dict(), strict=True)
    net.estimate, net.temperature = estimate, temperature
    with torch.no_grad():
        net.price_gain.copy_(gain * decay ** torch.arange(rounds, dtype=torch.float32))
    return net.eval()


def check_linear(shipped: HaloNet, study: HaloNet, inst) -> None:
    """Stop unless the study's ``linear`` rounds give the shipped network's ``log P``."""
    args = (inst.tasks[None], inst.robot_starts[None], inst.robot_depots[None])
    with torch.no_grad():
        a, b = offline_log_probs(shipped, *args), offline_log_probs(study, *args)
    if not torch.allclose(a, b, atol=1e-5):
        raise SystemExit("StudyNet's linear rounds differ from the shipped network's")


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    torch.set_num_threads(1)
    router = NumbaRouter()
    shipped = load_default_model()
    base = with_load_feedback(shipped, 0, 0.0)
    insts = {
        k: [generate(n, m, seed=50000 + s, depot=dep) for s in range(c)]
        for k, (n, m, dep, c) in CASES.items()
    }
    check_linear(shipped, variant(base, *VARIANTS["shipped: linear 3 x 2"]), insts["u99m5"][0])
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
