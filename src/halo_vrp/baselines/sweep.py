"""Cluster first, route second: angular sectors around one depot, a balanced assignment otherwise.

One depot (every robot starting there): tasks sorted by angle around it are cut into ``M``
contiguous sectors of equal estimated cost, for several rotations of the starting angle; each
task's cost estimate is then rescaled so that its sector's total equals the sector's routed
time, and the cuts are made again, a few times. Every pass routes all rotations' sectors in
one router call; the best makespan seen wins. Angles come from the positions; times from the
instance's own costs, so that slow robots end up with smaller sectors.

Robots at several places: robots sharing a start and a depot form a group; tasks go to groups
by a capacitated assignment on the time to visit a task from the group's start and depot
(``Instance.visit_times``; ``linear_sum_assignment`` over
slots, as many per group as it has robots), each group sweeps its tasks among its robots, and
groups whose routes come out long get fewer tasks in the next pass.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.instance import Instance
from halo_vrp.kernels import kernel
from halo_vrp.routing import Router, get_router, route_shares
from halo_vrp.solution import Solution

_LSA_MAX_TASKS = 2000  # above this the slot assignment matrix gets too big; assign greedily


def solve_sweep(
    instance: Instance,
    router: Router | None = None,
    rotations: int = 8,
    passes: int = 3,
    exact_assignment: bool = True,
) -> Solution:
    """Sweep (one depot) or balanced-assignment (otherwise) construction, then routing.

    Parameters
    ----------
    instance
        The problem.
    router
        Routes each robot's share; default ``get_router("numba")``.
    rotations
        Starting angles tried, spread over one sector's width, among robots sharing a depot.
    passes
        Rounds of cutting, routing and re-estimating the cost of each task.
    exact_assignment
        Robots at several places: tasks go to groups by the exact capacitated assignment
        (up to ``_LSA_MAX_TASKS`` tasks); ``False``: greedily by cost, as beyond that size,
        about 6 times faster at 1,000 tasks (15 ms against 90 ms) for a worse start.

    Returns
    -------
    Solution
        The allocation of least makespan found (the construction is deterministic).
    """
    router = get_router("numba") if router is None else router
    n, m = instance.num_tasks, instance.num_robots
    if n == 0:
        routes = [np.zeros(0, np.int64) for _ in range(m)]
    elif m == 1:
        _, out = route_shares(router, instance, np.zeros((1, n), np.int64))
        routes = out[0]
    else:
        groups = _groups(instance)
        rotations, passes = max(1, rotations), max(1, passes)
        if len(groups) == 1:
            group_of = np.zeros(n, np.int64)
            routes = _sweep(instance, router, groups, group_of, rotations, passes)[2]
        else:
            routes = _multi(instance, router, groups, rotations, passes, exact_assignment)
    return Solution(instance, routes)


def _initial_weights(tasks: np.ndarray, centre: np.ndarray, m: int) -> np.ndarray:
    """A task's share of a route: its spacing to near tasks plus its share of the way out.

    Shape ``(n,)``. Spacing (mean distance to the two nearest tasks) makes dense regions cheap
    per task; the radial term stands for the trip to the sector and back.
    """
    n = len(tasks)
    if n > 2:
        d, _ = cKDTree(tasks).query(tasks, k=3)
        spacing = d[:, 1:].mean(axis=1)
    else:
        spacing = np.ones(n)
    radial = np.linalg.norm(tasks - centre, axis=1)
    return spacing + 2.0 * radial * m / n + 1e-12


def _cuts(weights: np.ndarray, m: int) -> np.ndarray:
    """Sector of each position of an angular order, sectors of equal total weight, ``(n,)``."""
    cum = np.cumsum(weights)
    mid = cum - 0.5 * weights  # a task belongs where its middle falls
    return np.minimum((mid / cum[-1] * m).astype(np.int64), m - 1)


def _groups(inst: Instance) -> list[np.ndarray]:
    """Robots sharing both start and depot, who can split an angular order between them."""
    key = np.concatenate([inst.robot_starts, inst.robot_depots], axis=1)
    _, label = np.unique(key, axis=0, return_inverse=True)
    return [np.flatnonzero(label.reshape(-1) == g) for g in range(label.max() + 1)]


def _sweep(
    inst: Instance,
    router: Router,
    groups: list[np.ndarray],
    group_of: np.ndarray,
    rotations: int,
    passes: int,
):
    """Sweep each group's tasks (``group_of``, shape ``(N,)``) among the group's robots.

    Groups are independent once their tasks are fixed, so each keeps its own best rotation.
    Returns the assignment ``(N,)``, its route lengths ``(M,)`` and routes.
    """
    n, m = inst.num_tasks, inst.num_robots
    if all(len(g) == 1 for g in groups):
        rotations = passes = 1
    plans = []  # per group: task indices, orders (R, n_g) and weights (R, n_g) by position
    for g, robots in enumerate(groups):
        members = np.flatnonzero(group_of == g)
        if len(members) == 0:
            plans.append(None)
            continue
        centre = inst.robot_depots[robots[0]]
        rel = inst.tasks[members] - centre
        order = np.argsort(np.arctan2(rel[:, 1], rel[:, 0]), kind="stable")
        # rotation i starts the first sector i / rotations of a sector's width later
        width = len(members) / len(robots)
        shifts = (np.arange(rotations) * width / rotations).astype(np.int64) % len(members)
        orders = np.stack([np.roll(order, -s) for s in shifts])
        weights = _initial_weights(inst.tasks[members], centre, len(robots))[orders]
        plans.append((members, orders, weights))
    best_len = np.full(m, np.inf)
    best_assign = np.zeros(n, np.int64)
    best_routes: list[np.ndarray] = [np.zeros(0, np.int64) for _ in range(m)]
    for _ in range(passes):
        assign = np.zeros((rotations, n), np.int64)
        sectors = {}
        for g, plan in enumerate(plans):
            if plan is None:
                continue
            members, orders, weights = plan
            sectors[g] = np.stack([_cuts(w, len(groups[g])) for w in weights])  # by position
            for r in range(rotations):
                assign[r, members[orders[r]]] = groups[g][sectors[g][r]]
        lengths, routes = route_shares(router, inst, assign)
        for g, plan in enumerate(plans):
            robots = groups[g]
            if plan is None:
                best_len[robots] = 0.0
                continue
            members, orders, weights = plan
            r = int(np.argmin(lengths[:, robots].max(axis=1)))
            if lengths[r, robots].max() < best_len[robots].max():
                best_len[robots] = lengths[r, robots]
                best_assign[members] = assign[r, members]
                for i in robots:
                    best_routes[i] = routes[r][i]
            for r in range(rotations):
                # rescale each sector's weights to its routed length
                sec = sectors[g][r]
                totals = np.bincount(sec, weights=weights[r], minlength=len(robots))
                ratio = np.where(totals > 0, lengths[r, robots] / np.maximum(totals, 1e-300), 1.0)
                weights[r] = weights[r] * ratio[sec] + 1e-12
    return best_assign, best_len, best_routes


def _multi(inst: Instance, router: Router, groups, rotations: int, passes: int, exact: bool):
    """Tasks to groups by a capacitated assignment, then a sweep inside each group.

    Groups whose routes come out long get fewer tasks in the next pass.
    """
    n, m = inst.num_tasks, inst.num_robots
    heads = np.array([g[0] for g in groups])
    cost = inst.visit_times()[:, heads]
    sizes = np.array([len(g) for g in groups])
    per_robot = np.full(len(groups), -(-n // m), np.int64)
    best, best_key = None, None
    # the greedy assignment's pair order, cheapest first: the same cost in every pass
    exact = exact and n <= _LSA_MAX_TASKS
    order = None if exact else np.argsort(cost, axis=None, kind="stable")
    for _ in range(passes):
        group_of = _capacitated(cost, per_robot * sizes, order)
        _, lengths, routes = _sweep(inst, router, groups, group_of, rotations, min(passes, 2))
        key = (lengths.max(), lengths.sum())
        if best_key is None or key < best_key:
            best, best_key = routes, key
        counts = np.bincount(group_of, minlength=len(groups)) / sizes
        worst = np.array([lengths[g].max() for g in groups])
        # fewer tasks per robot where routes are long, more where short
        target = np.where(
            worst > 0, counts * lengths.mean() / np.maximum(worst, 1e-300), counts + 1
        )
        per_robot = np.maximum(1, np.ceil(0.5 * (counts + target)).astype(np.int64))
        short = n - (per_robot * sizes).sum()
        if short > 0:
            per_robot += -(-short // m)
    return best


def _capacitated(cost: np.ndarray, caps: np.ndarray, order: np.ndarray | None = None) -> np.ndarray:
    """Task-to-robot assignment with at most ``caps[i]`` tasks per robot.

    ``cost`` has shape ``(N, M)``; returns ``(N,)`` robot indices. Without ``order``, of least
    total cost (slots and ``linear_sum_assignment``; up to ``_LSA_MAX_TASKS`` tasks, else
    greedy); with ``order`` (``np.argsort(cost, axis=None, kind="stable")``), greedy by cost
    over it.
    """
    n = len(cost)
    if order is None and n <= _LSA_MAX_TASKS:
        from scipy.optimize import linear_sum_assignment  # heavy to import: only here

        slots = np.repeat(np.arange(cost.shape[1]), caps)
        rows, cols = linear_sum_assignment(cost[:, slots])
        assign = np.empty(n, np.int64)
        assign[rows] = slots[cols]
        return assign
    if order is None:
        order = np.argsort(cost, axis=None, kind="stable")
    return _greedy(
        np.ascontiguousarray(order, np.int64), n, cost.shape[1], np.asarray(caps, np.int64)
    )


@kernel(signature="i8[::1](i8[::1], i8, i8, i8[::1])")
def _greedy(order: np.ndarray, n: int, m: int, caps: np.ndarray) -> np.ndarray:
    """``_capacitated`` beyond ``_LSA_MAX_TASKS``: the (task, robot) pairs in ``order`` (flat
    indices into the ``(n, m)`` cost, cheapest first), each task to the first robot with room.

    Compiled, and done once every task is placed: a fleet of 1,000 robots with its 10,000
    virtual tasks walked 10 million pairs in Python three times (26 s of the online prior).
    """
    left = caps.copy()
    assign = np.full(n, -1, np.int64)
    todo = n
    for flat in order:
        t, i = flat // m, flat % m
        if assign[t] < 0 and left[i] > 0:
            assign[t] = i
            left[i] -= 1
            todo -= 1
            if todo == 0:
                break
    return assign
