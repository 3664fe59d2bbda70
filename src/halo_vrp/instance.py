"""The min-max routing instance: tasks, depots and a fleet, validated at construction.

Costs are the instance's own. By default they are float Euclidean distances between the
positions; an instance may instead carry an explicit travel-cost matrix (road or warehouse
distances), a service time per task and a speed per robot. A route's time is then its travel
cost over its robot's speed plus its tasks' service times, and the objective is the longest
route time (``Instance.route_time``, used by every check and report).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.kernels import kernel


def _points(name: str, value, allow_empty: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise HaloError(f"{name} must have shape (n, 2), got {arr.shape}")
    if not allow_empty and len(arr) == 0:
        raise HaloError(f"{name} is empty")
    if not np.isfinite(arr).all():
        bad = int(np.argwhere(~np.isfinite(arr).all(axis=1))[0, 0])
        raise HaloError(f"{name} has a non-finite coordinate at row {bad}")
    arr.setflags(write=False)
    return arr


def _vector(name: str, value, n: int, positive: bool) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,):
        raise HaloError(f"{name} must have shape ({n},), got {arr.shape}")
    bad = ~np.isfinite(arr) | ((arr <= 0) if positive else (arr < 0))
    if bad.any():
        rule = "positive" if positive else "non-negative"
        raise HaloError(
            f"{name} must be finite and {rule}; entry {int(np.argmax(bad))} is {arr[bad][0]}"
        )
    arr.setflags(write=False)
    return arr


# Matrices computed from symmetric data (shortest paths summed in another order each way) come
# out symmetric to rounding only: within this relative difference both ways they are made
# exactly symmetric, so that the methods for symmetric costs take them.
SYMMETRY_RTOL = 1e-9


def check_costs(value, node_ids: np.ndarray) -> np.ndarray:
    """A travel-cost matrix over the nodes ``node_ids`` (in its rows' order), checked: square,
    finite, non-negative, zero on the diagonal; symmetric within ``SYMMETRY_RTOL`` made exactly
    symmetric (the mean of both ways). Read-only."""
    n = len(node_ids)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise HaloError("the cost matrix holds a non-numeric entry") from None
    if arr.shape != (n, n):
        raise HaloError(f"the cost matrix must be {n} x {n} (one row per node), got {arr.shape}")
    for bad, what in (
        (~np.isfinite(arr), "a non-finite entry"),
        (arr < 0, "a negative entry"),
        (np.diag(np.diag(arr) != 0), "a non-zero diagonal entry"),
    ):
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise HaloError(
                f"the cost matrix has {what} from node {node_ids[i]} to node {node_ids[j]}"
                f" ({arr[i, j]})"
            )
    if not np.array_equal(arr, arr.T) and np.allclose(arr, arr.T, rtol=SYMMETRY_RTOL, atol=0):
        arr = (arr + arr.T) / 2  # a + b == b + a in floating point: exactly symmetric
    arr.setflags(write=False)
    return arr


def route_length(start: np.ndarray, end: np.ndarray, points: np.ndarray) -> float:
    """Euclidean length of the path ``start -> points[0] -> ... -> points[-1] -> end``.

    ``start``, ``end``: shape ``(2,)``; ``points``: shape ``(n, 2)``. An empty route has
    length 0 (the robot stays home).
    """
    if len(points) == 0:
        return 0.0
    if len(points) < 128:  # at most 128 legs: numpy sums them in one block (_short_length)
        f64 = np.float64
        c = np.ascontiguousarray
        return _short_length(c(start, dtype=f64), c(end, dtype=f64), c(points, dtype=f64))
    path = np.concatenate([start[None], points, end[None]])
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


@kernel(signature="f8(f8[::1], f8[::1], f8[:, ::1])")
def _short_length(start: np.ndarray, end: np.ndarray, points: np.ndarray) -> float:
    """``route_length`` of a path of at most 128 legs, compiled: the online planners call it
    tens of thousands of times a run, where numpy's dispatch took 20 times the arithmetic.

    The legs are added in numpy's order for a block of at most 128 values (sequentially under
    8, else in 8 interleaved partial sums), so the result is numpy's to the bit.
    """
    n = len(points) + 1
    legs = np.empty(n)
    px, py = start[0], start[1]
    for k in range(n):
        qx, qy = (points[k, 0], points[k, 1]) if k < n - 1 else (end[0], end[1])
        legs[k] = math.sqrt((qx - px) * (qx - px) + (qy - py) * (qy - py))
        px, py = qx, qy
    if n < 8:
        total = 0.0
        for k in range(n):
            total += legs[k]
        return total
    r = legs[:8].copy()
    full = n - n % 8
    for k in range(8, full):
        r[k % 8] += legs[k]
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for k in range(full, n):
        total += legs[k]
    return total


@dataclass(frozen=True)
class Instance:
    """A min-max multi-robot routing problem.

    Robot ``i`` starts at ``starts[i]`` (offline: its depot), visits its tasks and returns to
    its depot ``depots[i % K]``. Node ``k < K`` is depot ``k`` and node ``K + j`` is task ``j``:
    the order of the rows of ``costs``.

    Parameters
    ----------
    tasks
        Task positions, shape ``(N, 2)``.
    depots
        Depot positions, shape ``(K, 2)``; robot ``i`` belongs to depot ``i mod K``.
    num_robots
        Fleet size ``M >= 1``.
    starts
        Optional current robot locations, shape ``(M, 2)``; defaults to the robots' depots.
        Euclidean instances only.
    name
        Label used in outputs (the file stem for files).
    task_ids, depot_ids
        Node ids as in the input file, shapes ``(N,)`` and ``(K,)``; default: depots first,
        numbered from 1 as in VRPLIB, then tasks.
    costs
        Optional travel costs, shape ``(K + N, K + N)``, ``costs[a, b]`` from node ``a`` to node
        ``b``: finite, non-negative, zero on the diagonal, possibly asymmetric. ``None``: float
        Euclidean distances between positions.
    service
        Optional service time of each task, shape ``(N,)``, non-negative (default 0).
    speeds
        Optional speed of each robot, shape ``(M,)``, positive (default 1).
    embedded
        The positions are an embedding of ``costs`` (the file had no coordinates), good for the
        methods that need positions and for pictures, not for distances.
    """

    tasks: np.ndarray
    depots: np.ndarray
    num_robots: int
    starts: np.ndarray | None = None
    name: str = "instance"
    task_ids: np.ndarray | None = field(default=None)
    depot_ids: np.ndarray | None = field(default=None)
    costs: np.ndarray | None = None
    service: np.ndarray | None = None
    speeds: np.ndarray | None = None
    embedded: bool = False

    def __post_init__(self) -> None:
        tasks = _points("tasks", self.tasks, allow_empty=True)
        depots = _points("depots", self.depots)
        if isinstance(self.num_robots, bool) or int(self.num_robots) != self.num_robots:
            raise HaloError(f"number of robots must be an integer, got {self.num_robots!r}")
        m = int(self.num_robots)
        if m < 1:
            raise HaloError(f"number of robots must be at least 1, got {m}")
        object.__setattr__(self, "tasks", tasks)
        object.__setattr__(self, "depots", depots)
        object.__setattr__(self, "num_robots", m)
        if self.starts is not None:
            if self.costs is not None:
                raise HaloError("robots away from their depots need Euclidean costs")
            starts = _points("starts", self.starts)
            if len(starts) != m:
                raise HaloError(f"starts has {len(starts)} rows for {m} robots")
            object.__setattr__(self, "starts", starts)
        k = len(depots)
        depot_ids = np.arange(1, k + 1) if self.depot_ids is None else self.depot_ids
        task_ids = np.arange(k + 1, k + 1 + len(tasks)) if self.task_ids is None else self.task_ids
        for label, ids, n in (("depot_ids", depot_ids, k), ("task_ids", task_ids, len(tasks))):
            ids = np.asarray(ids, dtype=np.int64)
            if ids.shape != (n,):
                raise HaloError(f"{label} must have shape ({n},), got {ids.shape}")
            ids.setflags(write=False)
            object.__setattr__(self, label, ids)
        node_ids = np.concatenate([self.depot_ids, self.task_ids])
        if len(np.unique(node_ids)) != k + len(tasks):
            raise HaloError("node ids of depots and tasks must be unique")
        if self.costs is not None:
            object.__setattr__(self, "costs", check_costs(self.costs, node_ids))
        elif self.embedded:
            raise HaloError("embedded positions need a cost matrix")
        if self.service is not None:
            service = _vector("service times", self.service, len(tasks), positive=False)
            object.__setattr__(self, "service", service)
        if self.speeds is not None:
            object.__setattr__(self, "speeds", _vector("speeds", self.speeds, m, positive=True))

    @property
    def num_tasks(self) -> int:
        return len(self.tasks)

    @property
    def robot_depots(self) -> np.ndarray:
        """Each robot's depot, shape ``(M, 2)``."""
        return self.depots[self.robot_depot_nodes]

    @property
    def robot_depot_nodes(self) -> np.ndarray:
        """Each robot's depot as a node index (a row of ``costs``), shape ``(M,)``."""
        return np.arange(self.num_robots) % len(self.depots)

    @property
    def robot_starts(self) -> np.ndarray:
        """Each robot's current location, shape ``(M, 2)``."""
        return self.robot_depots if self.starts is None else self.starts

    @property
    def service_times(self) -> np.ndarray:
        """Each task's service time, shape ``(N,)`` (zeros by default)."""
        return np.zeros(self.num_tasks) if self.service is None else self.service

    @property
    def robot_speeds(self) -> np.ndarray:
        """Each robot's speed, shape ``(M,)`` (ones by default)."""
        return np.ones(self.num_robots) if self.speeds is None else self.speeds

    @property
    def euclidean(self) -> bool:
        """Costs are Euclidean distances between positions (no explicit matrix)."""
        return self.costs is None

    @property
    def timed(self) -> bool:
        """Service times or speeds other than the defaults change route times."""
        return (self.service is not None and bool(self.service.any())) or (
            self.speeds is not None and bool((self.speeds != 1).any())
        )

    @property
    def symmetric(self) -> bool:
        """Travel costs are the same both ways (always so for Euclidean costs)."""
        return self.costs is None or bool(np.array_equal(self.costs, self.costs.T))

    @property
    def scale(self) -> float:
        """Side of the bounding square of all nodes (1 when they coincide): the unit of length."""
        pts = np.concatenate([self.tasks, self.depots, self.robot_starts])
        side = float((pts.max(axis=0) - pts.min(axis=0)).max())
        return side if side > 0 else 1.0

    def travel_matrix(self) -> np.ndarray:
        """Travel costs between the nodes (depots, then tasks), shape ``(K + N, K + N)``.

        The explicit matrix, or the Euclidean distances of the positions (computed; at
        ``8 (K + N)^2`` bytes, meant for offline sizes).
        """
        if self.costs is not None:
            return self.costs
        from scipy.spatial.distance import cdist  # scipy loads slowly; most solves never come here

        pts = np.concatenate([self.depots, self.tasks])
        return cdist(pts, pts)

    def visit_times(self) -> np.ndarray:
        """Time for robot ``i`` to go from its start to task ``j``, serve it and reach its
        depot: shape ``(N, M)``."""
        if self.costs is None:
            there = np.linalg.norm(self.tasks[:, None] - self.robot_starts[None], axis=-1)
            there += np.linalg.norm(self.tasks[:, None] - self.robot_depots[None], axis=-1)
        else:
            k, depot = len(self.depots), self.robot_depot_nodes
            there = self.costs[depot, k:].T + self.costs[k:, depot]
        return there / self.robot_speeds + self.service_times[:, None]

    def lower_bound(self) -> float:
        """``max_j min_i`` of ``visit_times``: no route can beat it."""
        if self.num_tasks == 0:
            return 0.0
        return float(self.visit_times().min(axis=1).max())

    def route_time(self, robot: int, route: np.ndarray) -> float:
        """Time of robot ``robot`` on ``route`` (task indices in visiting order): its travel
        from its start through the tasks to its depot over its speed, plus the tasks' service
        times. An empty route takes 0 (the robot stays home)."""
        route = np.asarray(route, dtype=np.int64)
        if len(route) == 0:
            return 0.0
        if self.costs is None:
            start, end = self.robot_starts[robot], self.robot_depots[robot]
            travel = route_length(start, end, self.tasks[route])
        else:
            depot = self.robot_depot_nodes[robot]
            nodes = np.concatenate([[depot], len(self.depots) + route, [depot]])
            travel = float(self.costs[nodes[:-1], nodes[1:]].sum())
        if self.speeds is None and self.service is None:
            return travel
        return travel / float(self.robot_speeds[robot]) + float(self.service_times[route].sum())

    def with_robots(self, num_robots: int) -> Instance:
        """The same nodes with another fleet size (robot ``i`` at depot ``i mod K``)."""
        if self.speeds is not None and num_robots != self.num_robots:
            raise HaloError(
                f"the instance gives speeds of {self.num_robots} robots, not {num_robots}"
            )
        return Instance(
            self.tasks,
            self.depots,
            num_robots,
            name=self.name,
            task_ids=self.task_ids,
            depot_ids=self.depot_ids,
            costs=self.costs,
            service=self.service,
            speeds=self.speeds,
            embedded=self.embedded,
        )
