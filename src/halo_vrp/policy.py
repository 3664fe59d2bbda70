"""From the network's allocation to a :class:`~halo_vrp.Solution`: greedy or best of K samples.

The allocation is decoded from ``log P`` (B, N, M) of :class:`~halo_vrp.model.HaloNet`, and
every robot's share is routed by :func:`~halo_vrp.routing.base.route_allocation` (the numba
router unless another is given). No polish here: the min-max polish of the baselines is a
separate step, so the network's own contribution stays visible.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from halo_vrp.errors import HaloError
from halo_vrp.graph import build_graph
from halo_vrp.instance import Instance
from halo_vrp.model import HaloNet
from halo_vrp.routing.base import Router, route_allocation
from halo_vrp.solution import Solution

DECODES = ("greedy", "sample")


def default_router() -> Router:
    """The batched numba router with its default effort (``get_router("numba")``)."""
    from halo_vrp.routing import get_router

    return get_router("numba")


def offline_log_probs(model: HaloNet, tasks, starts, ends) -> torch.Tensor:
    """``log P`` (B, N, M) for offline instances: one graph each, infinite radii.

    ``tasks`` (B, N, 2), ``starts`` / ``ends`` (B, M, 2) in instance units.
    """
    g = build_graph(starts, ends, tasks, tau=math.inf, r=math.inf, k=model.config.knn)
    return model(g)


def sample_assignments(
    logp: torch.Tensor, samples: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``samples`` allocations per graph drawn from ``log P`` (B, N, M): shape (B, K, N)."""
    b, n, m = logp.shape
    if n == 0:
        return torch.zeros(b, samples, 0, dtype=torch.long)
    probs = logp.detach().exp().reshape(b * n, m)
    draws = torch.multinomial(probs, samples, replacement=True, generator=generator)
    return draws.reshape(b, n, samples).transpose(1, 2)


@torch.no_grad()
def greedy_lengths(model: HaloNet, tasks, starts, ends, router: Router | None = None) -> np.ndarray:
    """Route lengths (B, M) of the greedy allocations of a batch of equal-size instances."""
    router = router or default_router()
    was = model.training
    model.eval()
    logp = offline_log_probs(model, tasks, starts, ends)
    model.train(was)
    assign = logp.argmax(-1).numpy()
    lengths, _ = route_allocation(
        router, np.asarray(tasks, float), assign, np.asarray(starts, float), np.asarray(ends, float)
    )
    return lengths


@torch.no_grad()
def allocate(
    model: HaloNet,
    instance: Instance,
    decode: str = "greedy",
    samples: int = 8,
    seed: int = 0,
    router: Router | None = None,
) -> Solution:
    """Allocate and route one instance.

    Parameters
    ----------
    model
        A trained :class:`HaloNet` (e.g. :func:`halo_vrp.model.load_default_model`).
    decode
        ``greedy``: each task to its most probable robot; ``sample``: the best (least
        makespan) of ``samples`` allocations sampled from ``P`` and the greedy one.
    samples
        ``K`` for ``decode="sample"``.
    seed
        Seeds the sampling; same seed, same solution.
    router
        Single-robot router (default: :func:`default_router`).

    Returns
    -------
    Solution
        ``runtime_s`` is the wall time of graph, network, sampling and routing together.
    """
    if decode not in DECODES:
        raise HaloError(f"unknown decode {decode!r}; choose from {DECODES}")
    if decode == "sample" and samples < 1:
        raise HaloError(f"samples must be at least 1, got {samples}")
    router = router or default_router()
    method = "halo-greedy" if decode == "greedy" else f"halo-best{samples}"
    t0 = time.perf_counter()
    m = instance.num_robots
    if instance.num_tasks == 0:
        routes = [np.zeros(0, np.int64) for _ in range(m)]
        return Solution(instance, routes, method, time.perf_counter() - t0, seed)
    tasks = instance.tasks[None]
    starts, ends = instance.robot_starts[None], instance.robot_depots[None]
    model.eval()
    logp = offline_log_probs(model, tasks, starts, ends)  # (1, N, M)
    assign = logp.argmax(-1)  # (1, N)
    if decode == "sample":
        gen = torch.Generator().manual_seed(int(seed))
        drawn = sample_assignments(logp, samples, gen)[0]  # (K, N)
        assign = torch.cat([assign, drawn], 0)
    k = assign.shape[0]
    lengths, routes = route_allocation(
        router,
        np.repeat(tasks, k, 0),
        assign.numpy(),
        np.repeat(starts, k, 0),
        np.repeat(ends, k, 0),
    )
    best = int(np.argmin(lengths.max(axis=1)))  # first minimum: greedy wins ties
    runtime = time.perf_counter() - t0
    return Solution(instance, routes[best], method, runtime, seed)
