"""The paper's baseline: OR-Tools' routing solver with a global span cost on route length.

One vehicle per robot, starting at its location and ending at its depot. Arc costs are the
distances scaled to integers; the distance dimension's global span cost (coefficient 100) makes
the longest route dominate the objective. Known to leave robots unused on large instances.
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

    Nodes are the tasks, then every robot's start, then every robot's end; arc costs are the
    distances in integer units, and the distance dimension's global span cost
    (``span_coefficient``) makes the longest route dominate. ``free_unused``: leaving a start for
    its end directly costs 0, so an unused robot's route has length 0.
    """
    n, m = instance.num_tasks, instance.num_robots
    points = np.concatenate([instance.tasks, instance.robot_starts, instance.robot_depots])
    dist = np.linalg.norm(points[:, None] - points[None], axis=-1)
    arcs = np.rint(dist * (_UNITS / instance.scale)).astype(np.int64)
    starts = [n + i for i in range(m)]
    ends = [n + m + i for i in range(m)]
    if free_unused:
        for i in range(m):
            arcs[starts[i], ends[i]] = 0

    manager = pywrapcp.RoutingIndexManager(len(points), m, starts, ends)
    model = pywrapcp.RoutingModel(manager)
    arc_list = arcs.tolist()

    def distance(from_index: int, to_index: int) -> int:
        return arc_list[manager.IndexToNode(from_index)][manager.IndexToNode(to_index)]

    transit = model.RegisterTransitCallback(distance)
    model.SetArcCostEvaluatorOfAllVehicles(transit)
    horizon = int(arcs.max()) * (n + 2) + 1  # no route can be longer
    model.AddDimension(transit, 0, horizon, True, "distance")
    model.GetDimensionOrDie("distance").SetGlobalSpanCostCoefficient(span_coefficient)
    return manager, model


def solve_ortools(instance: Instance, time_limit_s: float = 10.0, seed: int = 0) -> Solution:
    """Solve with OR-Tools: cheapest-arc first solution, then guided local search.

    Parameters
    ----------
    instance
        The problem (several depots and robots away from their depots are fine).
    time_limit_s
        Wall-time limit of the search.
    seed
        Recorded in the solution; OR-Tools' search here has no random seed.

    Returns
    -------
    Solution
        ``method="ortools"``. Raises :class:`HaloError` when OR-Tools finds no solution.
    """
    t_start = time.perf_counter()
    n, m = instance.num_tasks, instance.num_robots
    if n == 0:
        routes = [np.zeros(0, np.int64) for _ in range(m)]
        return Solution(instance, routes, method="ortools", runtime_s=0.0, seed=seed)
    manager, model = minmax_model(instance)

    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.FromMilliseconds(max(1, int(round(time_limit_s * 1000))))
    assignment = model.SolveWithParameters(params)
    if assignment is None:
        raise HaloError(f"OR-Tools found no solution for {instance.name!r} in {time_limit_s} s")

    routes = []
    for i in range(m):
        route, index = [], assignment.Value(model.NextVar(model.Start(i)))
        while not model.IsEnd(index):
            route.append(manager.IndexToNode(index))
            index = assignment.Value(model.NextVar(index))
        routes.append(np.array(route, np.int64))
    return Solution(
        instance,
        routes,
        method="ortools",
        runtime_s=time.perf_counter() - t_start,
        seed=seed,
    )
