"""From the network's scores to a ``Solution``: the offline decode, in numpy.

The network (``HaloNet``, or its ONNX export ``halo_vrp.allocator.exported``) gives compatibility
scores ``u`` (T, N, M) of one instance under ``T`` turns of its anchors. Decoding turns them into
allocations and every robot's share is routed by ``route_shares`` (the numba router unless another
is given):

- **load feedback** (``load_rounds``, on by default): a one-shot network balances loads only
  through what message passing tells each robot, and greedy decoding of it left the longest route
  about 8 % above the mean at 5 robots. Each round takes the hard allocation, estimates every
  robot's route time (the convex hull of its tasks over its speed, plus their service times:
  ``halo_vrp.allocator.load_rounds``) and prices the robots above the mean (``u_ji -= a_r x_ri``,
  gains ``a_r = 4 x 0.95^r``); the prices of the round with the shortest estimated longest route are
  kept. No router call.
- **anchor turns** (``turns``, 4 by default, 1 above 20 robots): the network's scores under
  ``T`` turns of its anchors (``turn_shifts``), one forward pass for all of them, each turn
  with its own load rounds and its greedy allocation (each task to its most probable robot);
  ``turns=1`` is greedy decoding, the anchors as trained;
- **samples** (``samples``, 0 by default): ``K`` more allocations drawn from each turn's ``P``.

Every allocation is routed in one router call and the least makespan is kept. Greedy decoding
stays 2-8 % above the sweep, and samples barely differ from the argmax; turned anchors are the
network's answer to the sweep's several starting angles (docs: design decisions).

No polish here: the min-max polish of the baselines is a separate step, so the network's own
contribution stays visible. Nothing here imports torch: the ``halo`` method
(``halo_vrp.allocator.method``) runs the shipped networks' ONNX exports through it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from halo_vrp.allocator.load_rounds import hull_rounds
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.routing.base import Router, route_shares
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

# (starts (1, M, 2), ends (1, M, 2), tasks (1, N, 2), shift (T,)) -> u (T, N, M), float32
Scores = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def default_router() -> Router:
    """The batched numba router with its default effort (``get_router("numba")``)."""
    from halo_vrp.routing import get_router

    return get_router("numba")


def default_turns(num_robots: int) -> int:
    """The decode's turns when none are given: ``TURNS``, or 1 above
    ``TURNS_MAX_ROBOTS`` robots."""
    return TURNS if num_robots <= TURNS_MAX_ROBOTS else 1


def decode_name(num_robots: int, turns: int | None, samples: int, anchored: bool = True) -> str:
    """The name of a decode of ``num_robots`` robots: ``halo-greedy`` (one turn) or
    ``halo-turnsT``, then ``-samplesK`` with samples."""
    turns = default_turns(num_robots) if turns is None else turns
    turns = turns if anchored else 1  # no anchors to turn: every turn is the same network
    name = "halo-greedy" if turns == 1 else f"halo-turns{turns}"
    return f"{name}-samples{samples}" if samples else name


def turn_shifts(turns: int) -> np.ndarray:
    """Anchor shifts (T,) float32 of ``turns`` turns spread over one sector, the trained
    anchors first: ``(1/2 + t / T) mod 1``."""
    t = np.arange(turns, dtype=np.float32)
    return np.remainder(np.float32(0.5) + t / np.float32(turns), np.float32(1.0))


def load_gains(rounds: int) -> np.ndarray:
    """The gains ``a_r = LOAD_PRICE * LOAD_DECAY^r`` of rounds ``r = 0 .. rounds - 1``, (R,)
    float32."""
    return np.float32(LOAD_PRICE) * np.float32(LOAD_DECAY) ** np.arange(rounds, dtype=np.float32)


def load_prices(
    u,
    task_xy,
    robot_xy,
    depot_xy,
    view=None,
    robot_mask=None,
    rounds=LOAD_ROUNDS,
    *,
    service=None,
    speeds=None,
):
    """The prices (B, 1, M) of ``rounds`` load-feedback rounds (module docstring), the best
    round's, to subtract from the scores ``u`` (B, N, M).

    ``task_xy`` (B, N, 2), ``robot_xy`` / ``depot_xy`` (B, M, 2) in the instance's units;
    ``view`` (B, N, M) and ``robot_mask`` (B, M), bool: who sees what and which robots are real
    (default: everyone, all of them); ``service`` (B, N) and ``speeds`` (B, M): the tasks'
    service times and the robots' speeds, which the loads are times of (default: none, 1).
    """
    u = np.asarray(u, np.float32)
    b, n, m = u.shape
    view = np.ones((b, n, m), np.bool_) if view is None else np.asarray(view, np.bool_)
    robot_mask = np.ones((b, m), np.bool_) if robot_mask is None else np.asarray(robot_mask)
    service = np.zeros((b, n)) if service is None else np.broadcast_to(service, (b, n))
    speeds = np.ones((b, m)) if speeds is None else np.broadcast_to(speeds, (b, m))
    gains = load_gains(rounds)
    contiguous = np.ascontiguousarray  # the ahead-of-time kernel takes C-contiguous arrays
    x = hull_rounds(
        contiguous(u),
        contiguous(view),
        *(contiguous(a, np.float64) for a in (task_xy, robot_xy, depot_xy)),
        contiguous(service, np.float64),
        contiguous(speeds, np.float64),
        contiguous(robot_mask, np.bool_),
        gains.astype(np.float64),
        True,
    ).astype(np.float32)  # (R, B, M)
    return (gains[:, None, None] * x).sum(0)[:, None, :]


def _softmax(u: np.ndarray) -> np.ndarray:
    e = np.exp(u - u.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def sample_allocations(u: np.ndarray, samples: int, rng: np.random.Generator) -> np.ndarray:
    """``samples`` allocations (T, K, N) drawn from the softmax of the scores ``u`` (T, N, M)."""
    cum = np.cumsum(_softmax(u.astype(np.float64)), axis=-1)  # (T, N, M)
    draws = rng.random((u.shape[0], samples, u.shape[1]))  # (T, K, N)
    picked = (cum[:, None, :, :] < draws[..., None]).sum(-1)
    return np.minimum(picked, u.shape[2] - 1)


def decode(
    instance: Instance,
    scores: Scores,
    *,
    turns: int | None = None,
    anchored: bool = True,
    samples: int = 0,
    seed: int = 0,
    router: Router | None = None,
    load_rounds: int = LOAD_ROUNDS,
) -> Solution:
    """Allocate and route one instance: the best of the network's allocations under ``turns``
    turns of its anchors.

    Parameters
    ----------
    instance
        The instance; its coordinates go to ``scores`` as float32.
    scores
        The network: ``(starts (1, M, 2), ends (1, M, 2), tasks (1, N, 2), shift (T,)) -> u``
        (T, N, M) (``halo_vrp.allocator.exported.ExportedNetwork.scores`` or
        ``halo_vrp.allocator.policy.torch_scores``).
    turns
        Anchor turns (``turn_shifts``), each decoded greedily after its own load rounds; 1:
        the anchors as trained, one argmax routed once; ``None``: ``default_turns``.
    anchored
        Whether the network has anchors to turn (symmetry other than ``none``); without, one
        turn.
    samples
        Allocations sampled from each turn's ``P`` besides its argmax (0: none).
    seed
        Seeds the sampling; same seed, same solution.
    router
        Single-robot router (default: ``default_router``).
    load_rounds
        Rounds of load feedback before decoding (module docstring); 0: the network alone.

    Returns
    -------
    Solution
        The allocation of least makespan of the ``turns x (1 + samples)`` routed in one router
        call (the first on ties: the trained anchors' argmax); ``decode_name`` names it.
    """
    turns = default_turns(instance.num_robots) if turns is None else turns
    if turns < 1:
        raise HaloError(f"turns must be at least 1, got {turns}")
    if samples < 0:
        raise HaloError(f"samples must be non-negative, got {samples}")
    if load_rounds < 0:
        raise HaloError(f"load_rounds must be non-negative, got {load_rounds}")
    router = router or default_router()
    turns = turns if anchored else 1  # no anchors to turn: every turn is the same network
    m, n = instance.num_robots, instance.num_tasks
    if n == 0:
        return Solution(instance, [np.zeros(0, np.int64) for _ in range(m)])
    one = tuple(a[None] for a in (instance.robot_starts, instance.robot_depots, instance.tasks))
    u = np.asarray(scores(*(a.astype(np.float32) for a in one), turn_shifts(turns)), np.float32)
    if load_rounds:  # every robot sees every task offline: no view, no padding
        starts, ends, tasks = (np.repeat(a, turns, 0) for a in one)
        times = dict(service=instance.service_times, speeds=instance.robot_speeds)
        u = u - load_prices(u, tasks, starts, ends, rounds=load_rounds, **times)
    assign = u.argmax(-1)  # (T, N): the softmax keeps the order
    if samples:
        drawn = sample_allocations(u, samples, np.random.default_rng(int(seed)))
        assign = np.concatenate([assign[:, None], drawn], 1).reshape(-1, n)
    lengths, routes = route_shares(router, instance, assign)
    best = int(np.argmin(lengths.max(axis=1)))  # first minimum: the trained anchors win ties
    return Solution(instance, routes[best])
