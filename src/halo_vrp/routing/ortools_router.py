"""The paper's router: one OR-Tools routing solve per problem, guided local search optional."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.routing.batch import check_batch, path_lengths

# Integer arc costs after scaling the problem to the unit square: rounding then moves a path
# length by at most about ``c / (2 * _RESOLUTION)`` of the square's side.
_RESOLUTION = 1e6


def _solve_one(pts: np.ndarray, closed: bool, time_limit: float, gls: bool) -> np.ndarray:
    """Order of the tasks ``pts[1:-1]`` (shape ``(c + 2, 2)`` with start and end rows).

    A closed tour uses one depot node for start and end; an open path gets both.
    """
    c = len(pts) - 2
    nodes = pts[:-1] if closed else pts
    span = float(np.ptp(nodes, axis=0).max()) or 1.0
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    matrix = np.rint(dist * (_RESOLUTION / span)).astype(np.int64)
    end = 0 if closed else c + 1
    # OR-Tools takes 0.07 s to import: only when this router runs
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    manager = pywrapcp.RoutingIndexManager(len(nodes), 1, [0], [end])
    model = pywrapcp.RoutingModel(manager)
    model.SetArcCostEvaluatorOfAllVehicles(model.RegisterTransitMatrix(matrix.tolist()))
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    if gls:
        params.local_search_metaheuristic = (
            routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
        )
        params.time_limit.FromMilliseconds(max(1, int(round(time_limit * 1000))))
    else:
        params.local_search_metaheuristic = (
            routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
        )
    solution = model.SolveWithParameters(params)
    if solution is None:
        raise HaloError("OR-Tools found no route")  # cannot happen without side constraints
    order = []
    index = solution.Value(model.NextVar(model.Start(0)))
    while not model.IsEnd(index):
        order.append(manager.IndexToNode(index) - 1)
        index = solution.Value(model.NextVar(index))
    return np.asarray(order, dtype=np.int64)


@dataclass(frozen=True)
class ORToolsRouter:
    """One OR-Tools routing call per problem (the paper's router).

    Parameters
    ----------
    time_limit
        Seconds of guided local search per problem (unused without it).
    guided_local_search
        ``False``: path-cheapest-arc construction and plain descent to a local optimum, fast.
    """

    time_limit: float = 1.0
    guided_local_search: bool = True
    name: ClassVar[str] = "ortools"

    def __post_init__(self) -> None:
        if self.time_limit <= 0:
            raise HaloError(f"time_limit must be positive, got {self.time_limit}")

    def route(
        self, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Order each problem's tasks; see ``halo_vrp.routing.base.Router``."""
        starts, ends, tasks, counts = check_batch(starts, ends, tasks, counts)
        b, n = tasks.shape[:2]
        order = np.full((b, n), -1, dtype=np.int64)
        for g in range(b):
            c = int(counts[g])
            if c == 0:
                continue
            if c == 1:
                order[g, 0] = 0
                continue
            pts = np.concatenate([starts[g][None], tasks[g, :c], ends[g][None]])
            closed = bool(np.array_equal(starts[g], ends[g]))
            order[g, :c] = _solve_one(pts, closed, self.time_limit, self.guided_local_search)
        return order, path_lengths(starts, ends, tasks, counts, order)
