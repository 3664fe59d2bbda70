"""A consensus-based bundle auction among radio neighbours, with min-max bids.

Each robot builds its bundle by cheapest insertion and bids, for every task, the length its path
``start -> bundle -> end`` would have with the task inserted (lower is better: the bid favours a
short makespan, not a short total). Each round every robot announces its best bid; a robot whose
best bid beats the best bids of all its neighbours (ties to the lower robot, then the lower task)
is awarded that task, and awards reach every robot of the group (the ego robot, which hears them
all, relays them). Then bids on awarded tasks are withdrawn and the winners re-bid.

Bids only grow as a bundle grows (diminishing marginal gain), the condition under which CBBA
converges to the sequential greedy assignment; on a fully connected group only the global best
bid is a local best, so each round makes exactly the central greedy's next award and the result
is the central greedy assignment, tie-breaks included. On a sparser group several local bests
are awarded per round.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from halo_vrp.online.policies import RobotView


def _insertion(path_pts: np.ndarray, tasks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cheapest insertion of every task into one path.

    Parameters
    ----------
    path_pts
        Shape ``(p + 2, 2)``: start, the bundle in order, end.
    tasks
        Shape ``(k, 2)``.

    Returns
    -------
    length
        Shape ``(k,)``: the path's length with each task inserted at its cheapest place.
    where
        Shape ``(k,)``, int: the bundle index it would take.
    """
    a, b = path_pts[:-1], path_pts[1:]
    base = np.hypot(*(b - a).T)
    extra = (
        np.hypot(*(tasks[:, None] - a[None]).transpose(2, 0, 1))
        + np.hypot(*(tasks[:, None] - b[None]).transpose(2, 0, 1))
        - base[None]
    )
    where = np.argmin(extra, axis=1)  # first cheapest edge: deterministic ties
    return base.sum() + extra[np.arange(len(tasks)), where], where


def auction(
    starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, links: np.ndarray
) -> list[list[int]]:
    """Allocate and order ``tasks`` among robots by the bundle auction of the module docstring.

    Parameters
    ----------
    starts, ends
        Shape ``(R, 2)``: where each robot is and where its path ends.
    tasks
        Shape ``(k, 2)``.
    links
        Shape ``(R, R)``, bool, symmetric: which robots compare bids directly.

    Returns
    -------
    paths
        ``paths[r]``: robot ``r``'s tasks (indices into ``tasks``) in visiting order.
    """
    r, k = len(starts), len(tasks)
    paths: list[list[int]] = [[] for _ in range(r)]
    bid = np.empty((r, k))
    where = np.empty((r, k), dtype=np.int64)
    for i in range(r):
        bid[i], where[i] = _insertion(np.stack([starts[i], ends[i]]), tasks)
    links = np.asarray(links, dtype=bool) | np.eye(r, dtype=bool)
    left = np.ones(k, dtype=bool)
    while left.any():
        masked = np.where(left[None], bid, np.inf)
        best_task = np.argmin(masked, axis=1)  # lowest task on ties
        best = masked[np.arange(r), best_task]
        # (bid, robot) lexicographic: robot i wins if no linked robot has a better key
        better = (best[None] < best[:, None]) | (
            (best[None] == best[:, None]) & (np.arange(r)[None] < np.arange(r)[:, None])
        )
        winners = np.flatnonzero(~(better & links).any(axis=1) & np.isfinite(best))
        for i in winners:
            j = int(best_task[i])
            if not left[j]:
                continue  # two unlinked winners on one task: the lower robot keeps it
            left[j] = False
            paths[i].insert(int(where[i, j]), j)
        for i in winners:
            pts = np.concatenate([starts[i][None], tasks[paths[i]], ends[i][None]])
            bid[i], where[i] = _insertion(pts, tasks)
    return paths


@dataclass(frozen=True)
class CBBA:
    """Bundle auction over the ego robot and the robots it hears, on the tasks the ego knows.

    The ego robot runs the whole auction for its group (it knows their positions and depots
    from their messages) and keeps its own bundle; its neighbours run theirs, over the same
    merged knowledge, and so reach the same split where their views agree.
    """

    name: ClassVar[str] = "cbba"
    uses_neighbours: ClassVar[bool] = True
    uses_silent: ClassVar[bool] = False

    def plan(self, view: RobotView) -> np.ndarray:
        m = len(view.neighbour_ids)
        starts = np.concatenate([view.position[None], view.neighbour_positions])
        ends = np.concatenate([view.depot[None], view.neighbour_depots])
        links = np.ones((m + 1, m + 1), dtype=bool)
        links[1:, 1:] = view.neighbour_links
        paths = auction(starts, ends, view.task_positions, links)
        return view.task_ids[np.array(paths[0], dtype=np.int64)]
