"""From the network's allocation to a :class:`~halo_vrp.Solution`: greedy, sampled or balanced.

The allocation is decoded from ``log P`` (B, N, M) of :class:`~halo_vrp.model.HaloNet`, and
every robot's share is routed by :func:`~halo_vrp.routing.base.route_allocation` (the numba
router unless another is given). No polish here: the min-max polish of the baselines is a
separate step, so the network's own contribution stays visible.

Balanced decoding reads the network's scores as the cost of an assignment problem whose
min-max side condition (equal route lengths) is relaxed with one price per robot: each round
takes ``argmax_i (log P_ji + b_i)``, routes it, and lowers the price of the robots whose routes
came out long (a subgradient step on the dual, ``b_i -= s_t (L_i - mean L) / mean L``). The
network decides the shape of every robot's region; the prices only move the borders. It does
this for a few turns of the anchors at once (like a sweep's starting angles), the first of them
the greedy one, and keeps the allocation of least makespan seen, so it is never worse than
greedy.

The decaying steps stall before the routes are even: at 1000 tasks the scores of a border task
differ by more than the late steps move a price, so the longest route stays 2-3 % above the
mean. A few *fine* rounds follow, from the best prices: the longest robot's price drops just
enough that its ``q`` least-held tasks (smallest margin ``log P_ji + b_i - max_k (log P_jk +
b_k)``) go to their next robot, ``q`` about half its excess share of tasks. Every allocation is
still an argmax of the network's scores plus one price per robot.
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

DECODES = ("greedy", "sample", "balance")
BALANCE_ROUNDS = 24  # defaults of balanced decoding, chosen on generated instances (seeds 0-31,
# 50000+): 24 rounds instead of 12 at step 8, decay 0.9 were better on every dev set, most with one
# random depot at n = 1000 (3.16 -> 2.99), at twice the time
BALANCE_FINE = 12  # fine rounds (module docstring), chosen on the same dev sets: better on each
# (n = 1000 centre 2.669 -> 2.657, n = 99 m = 5 random depot 2.276 -> 2.269) at 1.4x the time,
# more than 36 plain rounds; 24 fine rounds gave the same allocations as 12
BALANCE_TURNS = 8  # chosen on the same dev sets: 8 turns instead of 4 were better on 6 of 7
# (n = 1000 one random depot 2.940 -> 2.921, n = 99 m = 5 2.241 -> 2.233, depot per robot n = 100
# 1.355 -> 1.345; n = 1000 centre the same, 2.639 / 2.640) at twice the time; 12 no better than 8
BALANCE_STEP = 8.0
BALANCE_DECAY = 0.9


def default_router() -> Router:
    """The batched numba router with its default effort (``get_router("numba")``)."""
    from halo_vrp.routing import get_router

    return get_router("numba")


def offline_log_probs(model: HaloNet, tasks, starts, ends, anchor_shift=None) -> torch.Tensor:
    """``log P`` (B, N, M) for offline instances: one graph each, infinite radii.

    ``tasks`` (B, N, 2), ``starts`` / ``ends`` (B, M, 2) in instance units; ``anchor_shift``
    (B,) turns the anchors (:func:`halo_vrp.model.robot_anchors`).
    """
    g = build_graph(starts, ends, tasks, tau=math.inf, r=math.inf, k=model.config.knn)
    return model(g, anchor_shift)


def balanced_assignments(
    logp: np.ndarray,
    route_lengths,
    rounds: int = BALANCE_ROUNDS,
    step: float = BALANCE_STEP,
    decay: float = BALANCE_DECAY,
    fine: int = BALANCE_FINE,
) -> tuple[np.ndarray, np.ndarray]:
    """Price-balanced argmax allocations of ``T`` score tables of one instance.

    Parameters
    ----------
    logp
        ``(T, N, M)`` log-probabilities (``-inf`` where a robot may not take a task).
    route_lengths
        ``assign (T, N) -> lengths (T, M)``: routes a batch of allocations.
    rounds, step, decay
        Round ``t`` moves the prices by ``step * decay**t`` times each robot's relative
        excess length.
    fine
        Fine rounds after those, from each table's best prices (module docstring).

    Returns
    -------
    assign
        ``((rounds + fine) * T, N)``: every allocation tried, round by round (the first ``T``
        are the plain argmax).
    lengths
        ``((rounds + fine) * T, M)``: their route lengths.
    """
    t, _, m = logp.shape
    prices = np.zeros((t, 1, m))
    best = np.full(t, np.inf)
    best_prices, best_length = prices.copy(), np.zeros((t, m))
    tried, lengths = [], []
    for k in range(rounds + fine):
        if k == rounds:  # the fine rounds start from each table's best allocation
            prices, length = best_prices.copy(), best_length.copy()
        if k >= rounds:
            prices = _shed_longest(logp, prices, length)
        assign = np.argmax(logp + prices, axis=-1)
        length = route_lengths(assign)
        tried.append(assign)
        lengths.append(length)
        better = length.max(axis=1) < best
        best[better] = length[better].max(axis=1)
        best_prices[better], best_length[better] = prices[better], length[better]
        if k < rounds:
            mean = np.maximum(length.mean(axis=1, keepdims=True), 1e-12)
            prices = prices - (step * decay**k * (length - mean) / mean)[:, None, :]
    return np.concatenate(tried), np.concatenate(lengths)


def _shed_longest(logp: np.ndarray, prices: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Prices (T, 1, M) under which each table's longest robot loses its ``q`` least-held tasks.

    ``length`` (T, M) are the routes of ``argmax(logp + prices)``; ``q`` is half the robot's
    share of tasks times its relative excess over the mean length, at least 1, and the robot
    keeps at least one task.
    """
    prices = prices.copy()
    score = logp + prices
    assign = score.argmax(axis=-1)
    for b in range(len(score)):
        r = int(np.argmax(length[b]))
        own = np.flatnonzero(assign[b] == r)
        if len(own) <= 1:
            continue
        held = score[b, own, r] - np.delete(score[b, own], r, axis=1).max(axis=1)
        excess = (length[b, r] - length[b].mean()) / max(length[b, r], 1e-12)
        q = min(max(1, round(0.5 * len(own) * excess)), len(own) - 1)
        prices[b, 0, r] -= np.sort(held)[q - 1] + 1e-6
    return prices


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


@torch.inference_mode()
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


@torch.inference_mode()
def allocate(
    model: HaloNet,
    instance: Instance,
    decode: str = "greedy",
    samples: int = 8,
    seed: int = 0,
    router: Router | None = None,
    rounds: int = BALANCE_ROUNDS,
    turns: int = BALANCE_TURNS,
    fine: int = BALANCE_FINE,
) -> Solution:
    """Allocate and route one instance.

    Parameters
    ----------
    model
        A trained :class:`HaloNet` (e.g. :func:`halo_vrp.model.load_default_model`).
    decode
        ``greedy``: each task to its most probable robot; ``sample``: the best (least
        makespan) of ``samples`` allocations sampled from ``P`` and the greedy one;
        ``balance``: the best of the price-balanced allocations (module docstring).
    samples
        ``K`` for ``decode="sample"``.
    rounds, turns, fine
        ``decode="balance"``: price rounds, anchor turns tried side by side (one when the
        model has no symmetry breaker) and fine rounds; ``(rounds + fine) * turns``
        allocations are routed in all.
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
    if decode == "balance" and (rounds < 1 or turns < 1 or fine < 0):
        raise HaloError(
            f"rounds and turns must be at least 1 and fine at least 0, got {rounds}, {turns}"
            f" and {fine}"
        )
    router = router or default_router()
    method = {"greedy": "halo-greedy", "sample": f"halo-best{samples}"}.get(decode, "halo-balance")
    t0 = time.perf_counter()
    m = instance.num_robots
    if instance.num_tasks == 0:
        routes = [np.zeros(0, np.int64) for _ in range(m)]
        return Solution(instance, routes, method, time.perf_counter() - t0, seed)
    tasks = instance.tasks[None]
    starts, ends = instance.robot_starts[None], instance.robot_depots[None]
    model.eval()
    if decode == "balance":
        return _allocate_balanced(model, instance, router, rounds, turns, fine, seed, t0, method)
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


def _allocate_balanced(model, instance, router, rounds, turns, fine, seed, t0, method) -> Solution:
    """``allocate(decode="balance")``: see the module docstring."""
    if model.config.symmetry == "none":
        turns = 1  # the anchors do not exist: every turn would give the same scores
    shift = torch.remainder(0.5 + torch.arange(turns) / turns, 1.0)  # turn 0 is the greedy one
    tasks = np.repeat(instance.tasks[None], turns, 0)
    starts = np.repeat(instance.robot_starts[None], turns, 0)
    ends = np.repeat(instance.robot_depots[None], turns, 0)
    logp = offline_log_probs(model, tasks, starts, ends, shift).numpy()  # (T, N, M)
    routes_tried: list[list[np.ndarray]] = []  # in the order of balanced_assignments' rows

    def route_lengths(assign: np.ndarray) -> np.ndarray:
        lengths, routes = route_allocation(router, tasks, assign, starts, ends)
        routes_tried.extend(routes)
        return lengths

    _, lengths = balanced_assignments(logp, route_lengths, rounds, fine=fine)
    best = int(np.argmin(lengths.max(axis=1)))  # first minimum: the greedy one wins ties
    runtime = time.perf_counter() - t0
    return Solution(instance, routes_tried[best], method, runtime, seed)
