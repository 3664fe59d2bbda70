"""The single-robot routing interface, and the one path from an allocation to routes.

Every router solves a batch of open paths ``start -> tasks (any order) -> end`` at once; a closed
tour is the case ``start == end``. Batches are padded: problem ``b`` uses the first
``counts[b]`` rows of ``tasks[b]``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance


class Router(Protocol):
    """Solves many small single-robot routing problems in one call."""

    name: str

    def route(
        self, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Order each problem's tasks.

        Parameters
        ----------
        starts, ends
            Shape ``(B, 2)``: where each path begins and ends.
        tasks
            Shape ``(B, n, 2)``, padded; rows at or past ``counts[b]`` are ignored.
        counts
            Shape ``(B,)``, int: number of tasks of each problem.

        Returns
        -------
        order
            Shape ``(B, n)``, int64: visiting order as row indices into ``tasks[b]``, the first
            ``counts[b]`` entries valid, ``-1`` after.
        length
            Shape ``(B,)``, float64: length of each path (0 when ``counts[b] == 0``).
        """
        ...


def route_allocation(
    router: Router,
    tasks: np.ndarray,
    assign: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    costs: np.ndarray | None = None,
) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """Route every robot's share of every instance in one router call.

    Parameters
    ----------
    tasks
        Shape ``(B, N, 2)``: the task locations of ``B`` instances with ``N`` tasks each; with
        ``costs``, shape ``(B, N)``: their nodes.
    assign
        Shape ``(B, N)``, int in ``[0, M)``: the robot each task is allocated to.
    starts, ends
        Shape ``(B, M, 2)``: robot locations and depots; with ``costs``, ``(B, M)`` nodes.
    costs
        Optional symmetric travel costs between nodes ``(V, V)``, for routers with a
        ``route_costs`` method (the numba router).

    Returns
    -------
    lengths
        Shape ``(B, M)``: each robot's route length.
    routes
        ``routes[b][i]``: robot ``i``'s tasks in instance ``b``, as indices into ``tasks[b]``,
        in visiting order.
    """
    b, n = assign.shape
    m = starts.shape[1]
    point = tasks.shape[2:]  # (2,) for coordinates, () for nodes
    group = (np.arange(b)[:, None] * m + assign).reshape(-1)  # (B*N,) flat (instance, robot)
    order = np.argsort(group, kind="stable")
    counts = np.bincount(group, minlength=b * m)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    width = max(int(counts.max()) if len(counts) else 0, 1)
    slot = np.arange(b * n) - np.repeat(offsets, counts)  # rank of each sorted task in its group
    flat_tasks = tasks.reshape(b * n, *point)[order]
    padded = np.zeros((b * m, width, *point), dtype=tasks.dtype)
    padded[group[order], slot] = flat_tasks
    task_index = np.full((b * m, width), -1, dtype=np.int64)
    task_index[group[order], slot] = order % n
    flat_starts, flat_ends = starts.reshape(b * m, *point), ends.reshape(b * m, *point)
    if costs is None:
        tour, length = router.route(flat_starts, flat_ends, padded, counts)
    elif hasattr(router, "route_costs"):
        tour, length = router.route_costs(costs, flat_starts, flat_ends, padded, counts)
    else:
        raise HaloError(f"the {router.name} router takes coordinates only, not a cost matrix")
    routes = [
        [task_index[g, tour[g, : counts[g]]] for g in range(bi * m, bi * m + m)] for bi in range(b)
    ]
    return length.reshape(b, m), routes


def route_shares(
    router: Router, instance: Instance, assign: np.ndarray
) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """Route ``B`` allocations of one instance in one router call, under its own costs.

    Parameters
    ----------
    instance
        Euclidean (routed on coordinates) or with a symmetric cost matrix (routed on nodes).
    assign
        Shape ``(B, N)``, int in ``[0, M)``: the robot each task is allocated to.

    Returns
    -------
    times
        Shape ``(B, M)``: each robot's route time (``Instance.route_time``).
    routes
        ``routes[b][i]``: robot ``i``'s task indices in allocation ``b``, in visiting order.
    """
    b, m = len(assign), instance.num_robots
    if instance.euclidean:
        tasks, starts, ends = instance.tasks, instance.robot_starts, instance.robot_depots
    else:
        if not instance.symmetric:
            raise HaloError("routing each robot's share needs symmetric costs (try ortools)")
        tasks = len(instance.depots) + np.arange(instance.num_tasks)
        starts = ends = instance.robot_depot_nodes
    lengths, routes = route_allocation(
        router,
        np.broadcast_to(tasks, (b, *tasks.shape)),
        assign,
        np.broadcast_to(starts, (b, *starts.shape)),
        np.broadcast_to(ends, (b, *ends.shape)),
        instance.costs,
    )
    if not instance.timed:
        return lengths, routes
    group = (np.arange(b)[:, None] * m + assign).reshape(-1)
    service = np.bincount(group, np.tile(instance.service_times, b), b * m).reshape(b, m)
    busy = np.bincount(group, minlength=b * m).reshape(b, m) > 0
    return np.where(busy, lengths / instance.robot_speeds + service, 0.0), routes
