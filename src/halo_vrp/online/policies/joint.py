"""The joint plan of a group of robots that know alike: the central polish, run on board.

Robots that just heard each other hold the same knowledge (each message carries everything its
sender knew, claims and plan included), and robots that each see the whole square see the same
tasks and each other. Such a *consensus group* can make a central decision without a
coordinator: every member runs the same deterministic computation on the same inputs and gets
the same plan, then executes only its own route. The computation is the receding-horizon polish
of the central reference ``polish-rh``: each member's route starts from its current plan (a heard
member's came in its message, mine went out in mine; a member only seen follows the joint plan
we made together last time), the group's other tasks are inserted where the longest route grows
least (``complete_routes``), and the min-max polish runs a fixed number of iterations with a
fixed seed (a count, not a clock: every member gets the same bits).
"""

from __future__ import annotations

import numpy as np

from halo_vrp.baselines.insertion import complete_routes
from halo_vrp.baselines.polish import polish, short_ruin_size
from halo_vrp.budget import Budget
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution

_CORNERS = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])


def sees_square(position: np.ndarray, obs_radius: float) -> bool:
    """Whether a robot at ``position`` (shape ``(2,)``) sees the whole unit square."""
    return bool((np.hypot(*(_CORNERS - position).T) <= obs_radius).all())


def joint_routes(
    tasks: np.ndarray,
    starts: np.ndarray,
    depots: np.ndarray,
    initial: list[list[int]],
    iterations: int,
) -> list[np.ndarray]:
    """The group's routes: ``initial`` completed and polished.

    Parameters
    ----------
    tasks
        Shape ``(p, 2)``: the group's pool, in a canonical order (ascending task ids).
    starts, depots
        Shape ``(g, 2)``: the members' positions and depots, members in ascending id.
    initial
        ``g`` lists of row indices into ``tasks``: where each member's route starts from
        (tasks in none are inserted by ``complete_routes``).
    iterations
        Polish iterations (seed 0): the result depends on the inputs alone.

    Returns
    -------
    list of numpy.ndarray
        ``g`` routes of row indices into ``tasks``, in visiting order; every row in one.
    """
    inst = Instance(tasks, depots, len(starts), starts=starts, name="joint")
    routes = complete_routes(inst, initial)
    if iterations > 0 and len(starts) > 1:
        short = short_ruin_size(len(tasks))
        start = Solution(inst, routes)
        routes = polish(start, Budget.steps(iterations), max_removed=short).routes
    return routes
