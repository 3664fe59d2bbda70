"""The single-robot routing interface, and the one path from an allocation to routes.

Every router solves a batch of open paths ``start -> tasks (any order) -> end`` at once; a closed
tour is the case ``start == end``. Batches are padded: problem ``b`` uses the first
``counts[b]`` rows of ``tasks[b]``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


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
) -> tuple[np.ndarray, list[list[np.ndarray]]]:
    """Route every robot's share of every instance in one router call.

    Parameters
    ----------
    tasks
        Shape ``(B, N, 2)``: the task locations of ``B`` instances with ``N`` tasks each.
    assign
        Shape ``(B, N)``, int in ``[0, M)``: the robot each task is allocated to.
    starts, ends
        Shape ``(B, M, 2)``: robot locations and depots.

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
    group = (np.arange(b)[:, None] * m + assign).reshape(-1)  # (B*N,) flat (instance, robot)
    order = np.argsort(group, kind="stable")
    counts = np.bincount(group, minlength=b * m)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    width = max(int(counts.max()) if len(counts) else 0, 1)
    slot = np.arange(b * n) - np.repeat(offsets, counts)  # rank of each sorted task in its group
    flat_tasks = tasks.reshape(-1, 2)[order]
    padded = np.zeros((b * m, width, 2))
    padded[group[order], slot] = flat_tasks
    task_index = np.full((b * m, width), -1, dtype=np.int64)
    task_index[group[order], slot] = order % n
    tour, length = router.route(starts.reshape(-1, 2), ends.reshape(-1, 2), padded, counts)
    routes = [
        [task_index[g, tour[g, : counts[g]]] for g in range(bi * m, bi * m + m)] for bi in range(b)
    ]
    return length.reshape(b, m), routes
