"""Small geometry the roster policies run at every replan: membership, the cheapest insertion
of points into a path, and a route of the ego robot's tasks."""

from __future__ import annotations

import math

import numpy as np

from halo_vrp.kernels import kernel
from halo_vrp.online.contract import RobotView


def member(robots: np.ndarray, among: np.ndarray, m: int) -> np.ndarray:
    """``np.isin(robots, among)`` for robot indices below ``m`` (``-1``: none, never among).

    A lookup table: it runs at every replan over up to ``N`` tasks' holders, where ``isin``'s
    sort was a visible share of a large run.
    """
    table = np.zeros(m + 1, dtype=bool)  # entry m: index -1
    table[np.asarray(among, dtype=np.int64)] = True
    return table[robots]


@kernel()
def cheapest_insertion(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Each point's cheapest insertion cost into the polyline ``path``, shape ``(q,)``.

    ``points``: shape ``(q, 2)``; ``path``: shape ``(L + 2, 2)``. The cost of inserting ``x``
    between ``a`` and ``b`` is ``|x - a| + |x - b| - |b - a|``. Compiled: late in a large run a
    robot knows thousands of others' tasks, and the ``(q, L + 1)`` arrays numpy built for this
    at every replan were a sixth of the run.
    """
    out = np.empty(len(points))
    for j in range(len(points)):
        x, y = points[j, 0], points[j, 1]
        best = np.inf
        for e in range(len(path) - 1):
            ax, ay, bx, by = path[e, 0], path[e, 1], path[e + 1, 0], path[e + 1, 1]
            c = (
                math.hypot(x - ax, y - ay)
                + math.hypot(x - bx, y - by)
                - math.hypot(bx - ax, by - ay)
            )
            best = min(best, c)
        out[j] = best
    return out


def route_on(router, view: RobotView, rows: np.ndarray) -> np.ndarray:
    """``rows`` (indices into the view's tasks) in ``router``'s visiting order, from the ego
    robot's position to its depot."""
    order, _ = router.route(
        view.position[None],
        view.depot[None],
        view.task_positions[rows][None],
        np.array([len(rows)]),
    )
    return rows[order[0, : len(rows)]]
