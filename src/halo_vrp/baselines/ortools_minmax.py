"""The paper's baseline: OR-Tools' routing solver with a global span cost on route length.

One vehicle per robot, starting at its location and ending at its depot (offline, and re-solved
over a receding horizon online: ``halo_vrp.online.policies.central.OrtoolsRH``). Arc costs are the
instance's own times (travel over speed, plus service) scaled to integers; the time dimension's
global span cost (coefficient 100) makes the longest route dominate the objective. Known to
leave robots unused on large instances.
"""

from __future__ import annotations

import time

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution

_UNITS = 1e6  # integer distance units per side of the instance's bounding square


def minmax_model(
    instance: Instance, span_coefficient: int = 100, free_unused: bool = True
) -> tuple[pywrapcp.RoutingIndexManager, pywrapcp.RoutingModel]:
    """OR-Tools' min-max routing model of ``instance`` (at least one task).

    Nodes are the tasks, then every robot's start, then every robot's end; an arc costs its
    travel over the robot's speed plus the service at its tail, in integer units (one transit
    callback per distinct speed; costs may be asymmetric), and the time dimension's global span
    cost (``span_coefficient``) makes the longest route dominate. ``free_unused``: leaving a
    start for its end directly costs 0, so an unused robot's route takes 0.
    """
    n, m = instance.num_tasks, instance.num_robots
    if instance.euclidean:
        points = np.concatenate([instance.tasks, instance.robot_starts, instance.robot_depots])
        travel = np.linalg.norm(points[:, None] - points[None], axis=-1)
    else:
        depot = instance.robot_depot_nodes
        nodes = np.concatenate([len(instance.depots) + np.arange(n), depot, depot])
        travel = instance.costs[np.ix_(nodes, nodes)]
    service = np.concatenate([instance.service_times, np.zeros(2 * m)])[:, None]
    starts = [n + i for i in range(m)]
    ends = [n + m + i for i in range(m)]
    speeds = instance.robot_speeds
    arcs = {}  # speed -> integer arc times (V, V)
    for speed in np.unique(speeds):
        times = np.rint((travel / speed + service) * (_UNITS / instance.scale)).astype(np.int64)
        if free_unused:
            times[starts, ends] = 0
        arcs[float(speed)] = times

    manager = pywrapcp.RoutingIndexManager(len(travel), m, starts, ends)
    model = pywrapcp.RoutingModel(manager)
    transits = {}
    for speed, times in arcs.items():
        # a matrix, not a Python callback: the same arcs and routes, 4-6 times faster (a
        # callback is a Python call per arc OR-Tools evaluates)
        transits[speed] = model.RegisterTransitMatrix(times.tolist())
    vehicle_transits = [transits[float(v)] for v in speeds]
    for i, transit in enumerate(vehicle_transits):
        model.SetArcCostEvaluatorOfVehicle(transit, i)
    horizon = max(int(t.max()) for t in arcs.values()) * (n + 2) + 1  # no route takes longer
    model.AddDimensionWithVehicleTransits(vehicle_transits, 0, horizon, True, "distance")
    model.GetDimensionOrDie("distance").SetGlobalSpanCostCoefficient(span_coefficient)
    return manager, model


def ortools_routes(
    instance: Instance,
    time_limit: float,
    solution_limit: int | None = None,
    span_coefficient: int = 100,
    fixed: dict[int, np.ndarray] | None = None,
    free_unused: bool = True,
    initial: list[np.ndarray] | None = None,
) -> list[np.ndarray] | None:
    """Min-max routes of ``instance`` from OR-Tools' routing solver, or ``None`` if none found.

    Parameters
    ----------
    instance
        Robot ``i`` starts at ``instance.robot_starts[i]`` and ends at
        ``instance.robot_depots[i]``.
    time_limit
        Wall-time limit of the call, the model's making included.
    solution_limit
        Stop after this many solutions (the first one counts); with a generous time limit the
        result then does not depend on wall time.
    span_coefficient
        Weight of the global span (longest route) against the sum of arc costs.
    fixed
        ``{robot: task indices}``: routes the search must keep as they are (they still count in
        the span).
    free_unused
        Whether a robot with no task costs nothing (offline: it stays home) rather than its
        way from its start to its depot (online: it still has to get home).
    initial
        Routes (every task in one, ``fixed`` ones as given) to start the local search from
        instead of the cheapest-arc construction; ignored if OR-Tools rejects them.

    Returns
    -------
    list of numpy.ndarray or None
        ``routes[i]``: robot ``i``'s task indices in visiting order.
    """
    started = time.perf_counter()
    n, m = instance.num_tasks, instance.num_robots
    if n == 0:
        return [np.zeros(0, np.int64) for _ in range(m)]
    manager, model = minmax_model(instance, span_coefficient, free_unused)
    for i, route in (fixed or {}).items():
        chain = [model.Start(i), *(manager.NodeToIndex(int(t)) for t in route), model.End(i)]
        for a, b in zip(chain, chain[1:], strict=False):
            model.solver().Add(model.NextVar(a) == b)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    left = time_limit - (time.perf_counter() - started)  # the model's making counts
    params.time_limit.FromMilliseconds(max(1, int(round(left * 1000))))
    if solution_limit is not None:
        params.solution_limit = int(solution_limit)
    assignment = None
    if initial is not None:
        model.CloseModelWithParameters(params)
        indices = [[manager.NodeToIndex(int(t)) for t in r] for r in initial]
        start = model.ReadAssignmentFromRoutes(indices, True)
        if start is not None:
            assignment = model.SolveFromAssignmentWithParameters(start, params)
    if assignment is None:
        assignment = model.SolveWithParameters(params)
    if assignment is None:
        return None
    routes = []
    for i in range(m):
        route, index = [], assignment.Value(model.NextVar(model.Start(i)))
        while not model.IsEnd(index):
            route.append(manager.IndexToNode(index))
            index = assignment.Value(model.NextVar(index))
        routes.append(np.array(route, np.int64))
    return routes


def solve_ortools(instance: Instance, time_limit: float = 10.0) -> Solution:
    """Solve with OR-Tools: cheapest-arc first solution, then guided local search.

    Parameters
    ----------
    instance
        The problem (several depots and robots away from their depots are fine).
    time_limit
        Wall-time limit of the search.

    Returns
    -------
    Solution
        Raises ``HaloError`` when OR-Tools finds no solution.
    """
    if instance.num_tasks == 0:
        return Solution(instance, [np.zeros(0, np.int64) for _ in range(instance.num_robots)])
    routes = ortools_routes(instance, time_limit)
    if routes is None:
        raise HaloError(f"OR-Tools found no solution for {instance.name!r} in {time_limit:.3g} s")
    return Solution(instance, routes)
