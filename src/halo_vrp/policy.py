"""From the network's scores to a ``Solution``: the decoding steps.

The network (``HaloNet``) gives compatibility scores ``u`` (B, N, M).
Decoding turns them into an allocation and every robot's share is routed by
``route_allocation`` (the numba router unless another is given):

- **load feedback** (``load_rounds``, on by default): a one-shot network balances loads only
  through what message passing tells each robot, and greedy decoding of it left the longest
  route about 8 % above the mean at 5 robots. Each round takes the hard allocation, estimates
  every robot's route with the convex hull of its tasks (``halo_vrp.load_rounds``) and
  prices the robots above the mean (``u_ji -= a_r x_ri``, gains ``a_r = 4 x 0.95^r``); the
  prices of the round with the shortest estimated longest route are kept. No router call.
- **anchor turns** (``turns``, 4 by default, 1 above 20 robots): the network's scores under
  ``T`` turns of its anchors (``turn_shifts``), one forward pass for all of them, each turn
  with its own load rounds and its greedy allocation (each task to its most probable robot);
  ``turns=1`` is greedy decoding, the anchors as trained;
- **samples** (``samples``, 0 by default): ``K`` more allocations drawn from each turn's ``P``.

Every allocation is routed in one router call and the least makespan is kept. Greedy decoding
stays 2-8 % above the sweep, and samples barely differ from the argmax; turned anchors are the
network's answer to the sweep's several starting angles (docs: design decisions).

No polish here: the min-max polish of the baselines is a separate step, so the network's own
contribution stays visible.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from halo_vrp.errors import HaloError
from halo_vrp.graph import build_graph
from halo_vrp.instance import Instance
from halo_vrp.load_rounds import hull_rounds
from halo_vrp.model import HaloNet, masked_log_softmax
from halo_vrp.routing.base import Router, route_allocation, route_shares
from halo_vrp.solution import Solution

# Load feedback, chosen on generated dev instances (99 tasks, 5 robots, one random depot):
# 60 rounds at 4 x 0.95^r keeping the best round gave a greedy mean makespan of 2.324 against
# 2.354 for the last round and 2.394 without rounds.
LOAD_ROUNDS = 60
LOAD_PRICE = 4.0
LOAD_DECAY = 0.95
# Anchor turns of the default decode, one above TURNS_MAX_ROBOTS robots: at 50 and 100 robots
# (1,000 tasks, centre depot) 4 turns gained at most 0.1 % over greedy at 2.5-8x the sweep's time
TURNS = 4
TURNS_MAX_ROBOTS = 20


def default_router() -> Router:
    """The batched numba router with its default effort (``get_router("numba")``)."""
    from halo_vrp.routing import get_router

    return get_router("numba")


def load_gains(rounds: int) -> torch.Tensor:
    """The gains ``a_r = LOAD_PRICE * LOAD_DECAY^r`` of rounds ``r = 0 .. rounds - 1``, (R,)."""
    return float(LOAD_PRICE) * LOAD_DECAY ** torch.arange(rounds, dtype=torch.float32)


def load_feedback(
    u: torch.Tensor,
    task_xy,
    robot_xy,
    depot_xy,
    view: torch.Tensor | None = None,
    robot_mask: torch.Tensor | None = None,
    rounds: int = LOAD_ROUNDS,
) -> torch.Tensor:
    """Scores ``u`` (B, N, M) less the prices of ``rounds`` load-feedback rounds (module
    docstring), the best round kept.

    ``task_xy`` (B, N, 2), ``robot_xy`` / ``depot_xy`` (B, M, 2) in any units (the estimate's
    ratios do not depend on them); ``view`` (B, N, M) and ``robot_mask`` (B, M), bool: who sees
    what and which robots are real (default: everyone, all of them).
    """
    gains = load_gains(rounds)
    b, n, m = u.shape
    view = torch.ones(b, n, m, dtype=torch.bool) if view is None else view
    robot_mask = torch.ones(b, m, dtype=torch.bool) if robot_mask is None else robot_mask
    x = hull_rounds(
        u.detach().numpy(),
        view.numpy(),
        *(torch.as_tensor(t).detach().double().numpy() for t in (task_xy, robot_xy, depot_xy)),
        robot_mask.numpy(),
        gains.double().numpy(),
        True,
    )
    x = torch.as_tensor(x, dtype=u.dtype)  # (R, B, M)
    return u - (gains[:, None, None] * x).sum(0)[:, None, :]


def log_probs(
    model: HaloNet,
    tasks,
    starts,
    ends,
    anchor_shift: torch.Tensor | None = None,
    *,
    load_rounds: int = LOAD_ROUNDS,
    forward=None,
) -> torch.Tensor:
    """``log P`` (B, N, M) of a batch of instances, every robot seeing every task.

    ``tasks`` (B, N, 2), ``starts`` / ``ends`` (B, M, 2) in instance units; ``anchor_shift``
    (B,) turns the anchors (``halo_vrp.anchors.robot_anchors``); ``load_rounds``: rounds of
    load feedback (0: the network alone); ``forward``: a callable ``GraphBatch -> log P`` run
    instead of ``model`` (e.g. a traced copy of it), for ``load_rounds = 0`` only.
    """
    if load_rounds < 0:
        raise HaloError(f"load_rounds must be non-negative, got {load_rounds}")
    if forward is not None and load_rounds:
        raise HaloError("a custom forward computes log P: it takes no load rounds")
    g = build_graph(starts, ends, tasks, k=model.config.knn)
    if not load_rounds:
        return model(g, anchor_shift) if forward is None else forward(g)
    view = g.task_robot.transpose(1, 2)
    u = model.scores(g, anchor_shift)
    u = load_feedback(u, g.task_xy, g.robot_xy, g.depot_xy, view, g.robot_mask, load_rounds)
    return masked_log_softmax(u, g)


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
    """Route lengths (B, M) of the network's greedy allocations (no load feedback) of a batch
    of equal-size instances: what training validates and baselines against."""
    router = router or default_router()
    was = model.training
    model.eval()
    logp = log_probs(model, tasks, starts, ends, load_rounds=0)
    model.train(was)
    assign = logp.argmax(-1).numpy()
    lengths, _ = route_allocation(
        router, np.asarray(tasks, float), assign, np.asarray(starts, float), np.asarray(ends, float)
    )
    return lengths


def default_turns(num_robots: int) -> int:
    """The decode's turns when none are given: ``TURNS``, or 1 above
    ``TURNS_MAX_ROBOTS`` robots."""
    return TURNS if num_robots <= TURNS_MAX_ROBOTS else 1


def turn_shifts(turns: int) -> torch.Tensor:
    """Anchor shifts (T,) of ``turns`` turns spread over one sector, the trained anchors first:
    ``(1/2 + t / T) mod 1``."""
    return torch.remainder(0.5 + torch.arange(turns, dtype=torch.float32) / turns, 1.0)


@torch.inference_mode()
def allocate(
    model: HaloNet,
    instance: Instance,
    turns: int | None = None,
    samples: int = 0,
    seed: int = 0,
    router: Router | None = None,
    load_rounds: int = LOAD_ROUNDS,
    scores=None,
) -> Solution:
    """Allocate and route one instance: the best of the network's allocations under ``turns``
    turns of its anchors.

    Parameters
    ----------
    model
        A trained ``HaloNet`` (e.g. ``halo_vrp.model.load_default_model``).
    turns
        Anchor turns (``turn_shifts``), each decoded greedily after its own load rounds; 1:
        the anchors as trained, one argmax routed once; ``None``: ``default_turns``. A
        network without anchors (symmetry ``none``) has one turn.
    samples
        Allocations sampled from each turn's ``P`` besides its argmax (0: none).
    seed
        Seeds the sampling; same seed, same solution.
    router
        Single-robot router (default: ``default_router``).
    load_rounds
        Rounds of load feedback before decoding (module docstring); 0: the network alone.
    scores
        A callable ``(starts, ends, tasks, shift) -> u`` run instead of ``model.scores`` on the
        graph (the traced network, ``halo_vrp.traced.traced_scores``).

    Returns
    -------
    Solution
        The allocation of least makespan of the ``turns x (1 + samples)`` routed in one router
        call (the first on ties: the trained anchors' argmax); ``runtime_s`` is the wall time
        of graph, network, decoding and routing together.
    """
    turns = default_turns(instance.num_robots) if turns is None else turns
    if turns < 1:
        raise HaloError(f"turns must be at least 1, got {turns}")
    if samples < 0:
        raise HaloError(f"samples must be non-negative, got {samples}")
    if load_rounds < 0:
        raise HaloError(f"load_rounds must be non-negative, got {load_rounds}")
    router = router or default_router()
    if model.config.symmetry == "none":
        turns = 1  # no anchors to turn: every turn is the same network
    method = "halo-greedy" if turns == 1 else f"halo-turns{turns}"
    if samples:
        method += f"-samples{samples}"
    t0 = time.perf_counter()
    m = instance.num_robots
    if instance.num_tasks == 0:
        routes = [np.zeros(0, np.int64) for _ in range(m)]
        return Solution(instance, routes, method, time.perf_counter() - t0, seed)
    one = tuple(a[None] for a in (instance.robot_starts, instance.robot_depots, instance.tasks))
    shift = turn_shifts(turns)
    model.eval()
    if scores is None:
        u = model.scores(build_graph(*one, k=model.config.knn), shift)
    else:
        u = scores(*(torch.tensor(a, dtype=torch.float32) for a in one), shift)
    if load_rounds:  # every robot sees every task offline: no view, no padding
        starts, ends, tasks = (np.repeat(a, turns, 0) for a in one)
        u = load_feedback(u, tasks, starts, ends, rounds=load_rounds)
    logp = torch.log_softmax(u, dim=-1)  # (T, N, M)
    assign = logp.argmax(-1)  # (T, N)
    if samples:
        gen = torch.Generator().manual_seed(int(seed))
        drawn = sample_assignments(logp, samples, gen)  # (T, S, N)
        assign = torch.cat([assign[:, None], drawn], 1).reshape(-1, instance.num_tasks)
    lengths, routes = route_shares(router, instance, assign.numpy())
    best = int(np.argmin(lengths.max(axis=1)))  # first minimum: the trained anchors win ties
    runtime = time.perf_counter() - t0
    return Solution(instance, routes[best], method, runtime, seed)
