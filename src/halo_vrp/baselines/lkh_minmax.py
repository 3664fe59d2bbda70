"""LKH-3 on the min-max mTSP, the field's classical reference, through ``elkai``'s bundled LKH.

``elkai`` 2.0.1 ships LKH-3.0.8; its private ``_elkai.solve_problem(params, problem)`` takes
LKH-3's own parameter and problem text, which is the only way to reach LKH-3's mTSP mode from
Python without a separate binary. It is private, hence the exact pin in ``pyproject.toml`` and
the validation of every returned route. It also leaves LKH's global state set for the mTSP, and a
later ``elkai.DistanceMatrix`` solve in the same process crashed it (a segmentation fault), so
every solve runs in a fresh child process.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution

# LKH works on integers; elkai silently degrades on float matrices. Normalised lengths are
# O(1), so 1e6 keeps six significant digits without overflowing LKH's int arithmetic.
_SCALE = 1e6


def solve_lkh(instance: Instance, time_limit: float = 10.0, seed: int = 0) -> Solution:
    """Min-max mTSP by LKH-3 (one depot, robots start at it), ``RUNS = 1`` within the limit.

    LKH-3 honours its time limit loosely (it checks it between trials); expect overruns of a
    few seconds at small limits.
    """
    try:
        from elkai import _elkai
    except ImportError:
        raise HaloError("the lkh method needs elkai: pip install 'halo-vrp[lkh]'") from None
    if len(instance.depots) != 1 or instance.starts is not None:
        raise HaloError("the lkh method supports one depot with every robot starting at it")
    m, n = instance.num_robots, instance.num_tasks
    if n + 1 < 3 or m > n:
        raise HaloError("the lkh method needs at least 2 tasks and no more robots than tasks")
    speeds = instance.robot_speeds
    if not instance.symmetric or np.ptp(speeds) > 0:
        raise HaloError("the lkh method needs symmetric costs and robots of one speed")
    # A task's service time split over the two edges that meet it in any route: a route's
    # weight is then its time, as LKH-3's min-max objective needs.
    half = 0.5 * np.concatenate([[0.0], instance.service_times])
    times = instance.travel_matrix() / speeds[0] + half[:, None] + half[None]
    np.fill_diagonal(times, 0.0)
    weights = np.rint(times * (_SCALE / instance.scale))
    problem = (
        f"NAME : {instance.name}\nTYPE : TSP\nDIMENSION : {n + 1}\n"
        "EDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n"
        + "\n".join(" ".join(map(str, row)) for row in weights.astype(np.int64))
        + "\nEOF\n"
    )
    params = (
        f"PROBLEM_FILE = :stdin:\nSALESMEN = {m}\nMTSP_OBJECTIVE = MINMAX\nRUNS = 1\n"
        f"TIME_LIMIT = {time_limit}\nSEED = {seed + 1}\nTRACE_LEVEL = 0\n"
    )
    spawn = multiprocessing.get_context("spawn")  # a clean LKH, whatever this process ran
    with ProcessPoolExecutor(1, mp_context=spawn) as child:
        raw = child.submit(_elkai.solve_problem, params, problem).result()
    tour = np.asarray(raw, dtype=np.int64) - 1
    # ids 0 and >= n + 1 are the depot and its copies, i.e. route breaks; rotate to one first.
    breaks = (tour == 0) | (tour > n)
    tour = np.roll(tour, -int(np.argmax(breaks)))
    breaks = np.roll(breaks, -int(np.argmax(breaks)))
    routes = [seg[1:] - 1 for seg in np.split(tour, np.flatnonzero(breaks)) if len(seg) > 1]
    routes += [np.zeros(0, np.int64)] * (m - len(routes))
    solution = Solution(instance, routes)
    solution.validate()
    return solution
