"""The roster prior: a split of the square among the whole fleet, agreed without a message.

Before the mission every robot holds the fleet's roster (each robot's depot: a robot's depot
is its published home), the mission's task count ``N``, and knows that tasks are
spread uniformly. From these alone each robot solves the same offline min-max problem: ``G x G``
virtual tasks on a regular grid, every robot at its depot, solved by a construction (the HALO
allocator, greedy, or the sweep) and a fixed number of min-max polish iterations (a count, not
a clock, so every robot gets the same bits). A point of the square then belongs to the robot
whose route holds the virtual task nearest to it, and each robot's virtual route length, scaled
to ``N`` tasks, says when the fleet expects it to be done.

This is the coordination a radio cannot give at ``comm_radius = 0.05``: two robots that never meet
still agree on who owns a task, because they computed the same table. The polish does most of the
work (at 10 robots and 100 tasks, routing the real tasks by the split: 1.29 sweep-built and
polished, 1.54 with the network alone); the policies ``halo`` and ``roster`` report the
network-built and the sweep-built priors side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from halo_vrp.errors import HaloError

# The network allocates the virtual tasks while robots x virtual tasks stays at most this; the
# sweep beyond. Its pair features grow as that product: at 1,000 robots (10,000 virtual tasks)
# the network took 62 s and 10.7 GB and built a 3.6x longer makespan than the sweep (1.233 vs
# 0.339; both 0.145 polished), the sweep 27 s and 0.9 GB. 3M pairs is about 550 robots.
NETWORK_MAX_PAIRS = 3_000_000


def grid_side(num_robots: int) -> int:
    """Virtual tasks per side: about ten per robot, at least ten per side.

    Ten per robot is enough to draw the split; more only slows the offline solve (at 10 robots
    a 16 x 16 grid split no better than 10 x 10: 1.35 vs 1.29 offline).
    """
    return max(10, math.ceil(math.sqrt(10 * num_robots)))


@dataclass(frozen=True)
class RosterPrior:
    """The split of the square among a fleet (module docstring).

    Attributes
    ----------
    grid
        Shape ``(G * G, 2)``: the virtual tasks.
    labels
        Shape ``(G * G,)``, int64: the robot owning each virtual task.
    lengths
        Shape ``(M,)``: each robot's route over its virtual tasks, depot to depot, times
        ``sqrt(num_tasks / G^2)`` (a tour through ``n`` uniform points grows as ``sqrt(n)``):
        about when the fleet expects robot ``i`` to be done with its share.
    side
        ``G``: the grid has ``G`` virtual tasks per side, row-major in ``x`` then ``y``.
    """

    grid: np.ndarray
    labels: np.ndarray
    lengths: np.ndarray
    side: int

    def owners(self, points: np.ndarray) -> np.ndarray:
        """Shape ``(n,)``, int64: the robot owning each of ``points`` (shape ``(n, 2)``).

        The nearest virtual task of a regular grid is the one of the cell a point falls in
        (per axis, the nearest tick): an index computation instead of a k-d tree query, which
        cost a third of a millisecond at every replan of a large run. A point halfway between
        two ticks goes to the upper one (the k-d tree's choice there was arbitrary).
        """
        if len(points) == 0:
            return np.zeros(0, dtype=np.int64)
        cell = np.floor(np.asarray(points, dtype=np.float64) * self.side).astype(np.int64)
        cell = cell.clip(0, self.side - 1)
        return self.labels[cell[:, 0] * self.side + cell[:, 1]]


def roster_prior(
    depots: np.ndarray, num_tasks: int, method: str = "halo", iterations: int = 2000
) -> RosterPrior:
    """The roster prior of a fleet at ``depots`` (shape ``(M, 2)``) for ``num_tasks`` tasks.

    ``method``: the offline construction (``"halo"``: the shipped default network, greedy and
    without load rounds, as the online results were measured, up to ``NETWORK_MAX_PAIRS``
    robot x virtual-task pairs, the sweep beyond; a model file: that network, the same way;
    ``"sweep"``);
    ``iterations``: min-max polish iterations after it (a count, not a time, so every robot
    gets the same bits). Cached: in the simulator every robot computes the same.
    """
    depots = np.ascontiguousarray(depots, dtype=np.float64)
    if depots.ndim != 2 or depots.shape[1] != 2 or len(depots) == 0:
        raise HaloError(
            f"the roster prior needs the fleet's depots, shape (M, 2); got {depots.shape}"
        )
    return _prior(depots.tobytes(), len(depots), int(num_tasks), method, iterations)


@lru_cache(maxsize=8)
def _prior(
    depots_bytes: bytes, m: int, num_tasks: int, method: str, iterations: int
) -> RosterPrior:
    from halo_vrp.baselines.polish import polish, short_ruin_size
    from halo_vrp.baselines.sweep import solve_sweep
    from halo_vrp.budget import Budget
    from halo_vrp.instance import Instance

    depots = np.frombuffer(depots_bytes, dtype=np.float64).reshape(m, 2)
    side = grid_side(m)
    ticks = (np.arange(side) + 0.5) / side
    grid = np.stack(np.meshgrid(ticks, ticks, indexing="ij"), axis=-1).reshape(-1, 2)
    instance = Instance(grid, depots, m)
    if method != "sweep" and m * len(grid) <= NETWORK_MAX_PAIRS:
        from halo_vrp.allocator.model import load_network
        from halo_vrp.allocator.policy import allocate

        weights = "default" if method == "halo" else method
        solution = allocate(load_network(weights), instance, turns=1, load_rounds=0)
    else:
        solution = solve_sweep(instance)
    if iterations > 0:
        short = short_ruin_size(len(grid))
        solution = polish(solution, Budget.steps(iterations), max_removed=short)
    labels = np.full(len(grid), -1, dtype=np.int64)
    for i, route in enumerate(solution.routes):
        labels[np.asarray(route, dtype=np.int64)] = i
    # a rough scaling (the depot legs do not grow): exact when real and virtual counts match
    lengths = solution.route_lengths() * math.sqrt(max(num_tasks, 1) / len(grid))
    return RosterPrior(grid, labels, lengths, side)
