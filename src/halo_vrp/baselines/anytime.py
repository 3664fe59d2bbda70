"""``anytime``, the default offline method: a start that fits the budget, then the polish.

One depot and fewer than 10 robots: the ``halo`` decode, whose allocation matches the sweep's
at half its time and so leaves the polish more of a small budget. Otherwise (robots at several
places, or 10 robots and more, where the decode grows slow and the sweep fast), or when the
decode's estimated time would not leave a sixth of the budget: the sweep's first pass (one
assignment, one rotation), a fraction of the whole sweep's time (``docs/design.md``, "The
anytime solve"). The polish (``halo_vrp.baselines.polish``) then runs to the budget's end.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.budget import Budget
from halo_vrp.instance import Instance
from halo_vrp.options import SolveOptions
from halo_vrp.solution import Solution

# Below this much time left after the start a polish would spend it on its set-up (costs and
# neighbour lists) and overrun the budget: the start is returned as it is.
MIN_POLISH_S = 0.002

HALO_START_BELOW_ROBOTS = 10  # anytime starts from the halo decode below this fleet size


def halo_start(instance: Instance) -> bool:
    """Whether ``anytime`` starts from the ``halo`` decode: every robot starts and ends at one
    place, and there are fewer than ``HALO_START_BELOW_ROBOTS`` of them."""
    places = np.concatenate([instance.robot_starts, instance.robot_depots])
    return instance.num_robots < HALO_START_BELOW_ROBOTS and bool((places == places[0]).all())


# What the starts take on the reference machine (one thread of a 2-core box), to choose one
# that fits a budget: the halo decode 0.5 ms and, per turn, 15 us a task plus 0.01 us per task
# squared (3.7, 6.5 and 101 ms at 50, 100 and 1,000 tasks with 4 turns); the exact assignment
# of the sweep's first pass with robots at several places 0.09 us per task squared (90 ms at
# 1,000 tasks).
def decode_time_s(num_tasks: int, turns: int) -> float:
    """The halo decode's estimated time on ``num_tasks`` tasks with ``turns`` turns."""
    return 5e-4 + turns * (1.5e-5 * num_tasks + 1e-8 * num_tasks**2)


def assignment_time_s(num_tasks: int) -> float:
    """The sweep's exact capacitated assignment's estimated time on ``num_tasks`` tasks."""
    return 9e-8 * num_tasks**2


def first_pass_time_s(num_tasks: int) -> float:
    """The sweep's first pass's estimated routing time (15 us a task: 17.5 ms at pcb1173)."""
    return 1.5e-5 * num_tasks


def polish_setup_s(num_tasks: int) -> float:
    """The polish's estimated set-up and first call, and ``MIN_POLISH_S`` to search in: 12 us
    a task, of which the costs and neighbour lists take 6 (7 ms at pcb1173) and bringing every
    route of a hurried start to its intra-route optimum, which no clock can cut, most of the
    rest (2.3-3.7 ms at rat783)."""
    return MIN_POLISH_S + 1.2e-5 * num_tasks


def start(instance: Instance, options: SolveOptions, budget: Budget) -> tuple[Solution, str]:
    """``anytime``'s start and its name: the halo decode where ``halo_start`` allows it and its
    estimated time leaves a sixth of what is left of the budget; else the sweep's first pass,
    its assignment exact where that takes at most half of it, and its routes with the
    router's kicks where those take at most half too. A budget of steps takes the best start.

    Below those, the decode or the exact assignment alone would overrun the budget: at 5 ms,
    100 tasks and 5 robots, the 4-turn decode ran 2.3 times over it beside another worker.
    Decoding fewer turns to fit was no better than the sweep's first pass polished.
    """
    from halo_vrp.allocator.decode import default_turns
    from halo_vrp.allocator.method import solve_halo
    from halo_vrp.baselines.sweep import solve_sweep
    from halo_vrp.routing.numba_router import NumbaRouter

    n, left = instance.num_tasks, budget.left()
    turns = options.turns or default_turns(instance.num_robots)
    if halo_start(instance) and (left is None or 1.2 * decode_time_s(n, turns) <= left):
        return solve_halo(instance, options)
    exact = left is None or assignment_time_s(n) <= left / 2
    # in a hurry, routes without the router's kicks: 2.5-3 times faster (pcb1173, 3 robots:
    # 7.4 ms against 17.5 ms), the start up to 7 % longer
    hurry = left is not None and first_pass_time_s(n) > left / 2
    router = NumbaRouter(kicks=0) if hurry else None
    first = solve_sweep(instance, router, rotations=1, passes=1, exact_assignment=exact)
    return first, "sweep-1pass"


def solve_anytime(
    instance: Instance, options: SolveOptions, budget: Budget
) -> tuple[Solution, str]:
    """The start (``start``), then the polish to the budget's end, unless too little of it is
    left for the polish's set-up."""
    from halo_vrp.baselines.polish import polish

    first, name = start(instance, options, budget)
    left = budget.left()
    if left is not None and left < polish_setup_s(instance.num_tasks):
        return first, name
    return polish(first, budget, seed=options.seed), f"{name}+polish"
