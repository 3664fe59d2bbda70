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

from halo_vrp.kernels import kernel
from halo_vrp.online.contract import Policy, RobotView


@kernel()
def _distances(starts, ends, tasks):
    """Every distance an auction uses, computed once (each as the bid formulas compute it).

    Returns ``dist`` (shape ``(k, k)``: task to task), ``to_start`` and ``to_end`` (shape
    ``(R, k)``: each robot's start and end to each task) and ``start_end`` (shape ``(R,)``).
    ``dist`` is symmetric bit for bit (each pair computed once). Its ``k^2 / 2`` entries use
    ``sqrt(dx^2 + dy^2)`` rather than ``hypot`` (which guards against overflow, needless in the
    unit square): 5x faster at 700 tasks, within an ulp of it.
    """
    r, k = starts.shape[0], tasks.shape[0]
    dist = np.zeros((k, k))
    for a in range(k):
        ax, ay = tasks[a, 0], tasks[a, 1]
        for b in range(a + 1, k):
            dx, dy = tasks[b, 0] - ax, tasks[b, 1] - ay
            dist[a, b] = dist[b, a] = np.sqrt(dx * dx + dy * dy)
    to_start, to_end, start_end = np.empty((r, k)), np.empty((r, k)), np.empty(r)
    for i in range(r):
        sx, sy, ex, ey = starts[i, 0], starts[i, 1], ends[i, 0], ends[i, 1]
        start_end[i] = np.hypot(ex - sx, ey - sy)
        for t in range(k):
            to_start[i, t] = np.hypot(tasks[t, 0] - sx, tasks[t, 1] - sy)
            to_end[i, t] = np.hypot(ex - tasks[t, 0], ey - tasks[t, 1])
    return dist, to_start, to_end, start_end


@kernel(inline="always")
def _leg(a, b, i, dist, to_start, to_end, start_end):
    """Length of the leg from path node ``a`` (a task or ``-1``) to ``b`` (a task or ``-2``)."""
    if a >= 0:
        return dist[a, b] if b >= 0 else to_end[i, a]
    return to_start[i, b] if b >= 0 else start_end[i]


@kernel()
def _best_edge(path, legs, count, i, t, dist, to_start, to_end):
    """Cheapest insertion of task ``t`` into robot ``i``'s path: (extra length, edge index).

    The path is ``start, tasks[path[:count]], end``; edge ``e`` joins node ``e`` and ``e + 1``
    of it and is ``legs[e]`` long. Ties go to the first edge, as ``argmin`` would.
    """
    best, where = np.inf, 0
    # row t of the symmetric table: the path's tasks are scattered, one row stays in cache
    row = dist[t]
    da = to_start[i, t]
    for e in range(count):
        db = row[path[e]]
        extra = da + db - legs[e]
        if extra < best:
            best, where = extra, e
        da = db
    extra = da + to_end[i, t] - legs[count]
    if extra < best:
        best, where = extra, count
    return best, where


@kernel(signature="Tuple((i8[:, ::1], i8[::1]))(f8[:, ::1], f8[:, ::1], f8[:, ::1], b1[:, ::1])")
def _auction(starts, ends, tasks, links):
    """The bundle auction of the module docstring; returns paths (R, k) and counts (R,).

    Written by hand and compiled because it runs at every replan of every robot: bids are kept
    per (robot, task) and, after an award, updated from the two new edges of the winner's path;
    only the tasks whose cheapest edge was the one replaced are re-scanned. That makes an
    auction O(R k^2) instead of O(R k^2 p) with p the bundle length. The distances are looked
    up in tables made once (``_distances``): computing each again at every round was most
    of a large run's time. The sums are the same, term by term, so the bids are the same bits.
    """
    r, k = starts.shape[0], tasks.shape[0]
    dist, to_start, to_end, start_end = _distances(starts, ends, tasks)
    paths = np.zeros((r, k), dtype=np.int64)
    legs = np.zeros((r, k + 1))  # legs[i, e]: length of edge e of robot i's path
    counts = np.zeros(r, dtype=np.int64)
    length = np.zeros(r)
    extra = np.empty((r, k))
    where = np.zeros((r, k), dtype=np.int64)
    for i in range(r):
        length[i] = legs[i, 0] = start_end[i]
        for t in range(k):
            extra[i, t], where[i, t] = _best_edge(
                paths[i], legs[i], 0, i, t, dist, to_start, to_end
            )
    left = np.ones(k, dtype=np.bool_)
    n_left = k
    best_task = np.zeros(r, dtype=np.int64)
    best = np.empty(r)
    winner = np.zeros(r, dtype=np.bool_)
    while n_left > 0:
        for i in range(r):
            best[i], best_task[i] = np.inf, 0
            for t in range(k):
                if left[t] and length[i] + extra[i, t] < best[i]:
                    best[i], best_task[i] = length[i] + extra[i, t], t
        for i in range(r):
            winner[i] = np.isfinite(best[i])
            for u in range(r):
                if u != i and links[i, u]:
                    if best[u] < best[i] or (best[u] == best[i] and u < i):
                        winner[i] = False
                        break
        for i in range(r):
            if not winner[i]:
                continue
            j = best_task[i]
            if not left[j]:
                continue  # two unlinked winners on one task: the lower robot keeps it
            left[j] = False
            n_left -= 1
            w, c = where[i, j], counts[i]
            length[i] += extra[i, j]
            for e in range(c, w, -1):
                paths[i, e] = paths[i, e - 1]
                legs[i, e + 1] = legs[i, e]
            paths[i, w] = j
            counts[i] = c + 1
            # the two new edges, w: a -> j and w + 1: j -> b
            a = paths[i, w - 1] if w > 0 else -1
            b = paths[i, w + 1] if w + 1 < counts[i] else -2
            aj = _leg(a, j, i, dist, to_start, to_end, start_end)
            jb = _leg(j, b, i, dist, to_start, to_end, start_end)
            legs[i, w], legs[i, w + 1] = aj, jb
            # the rows of the distances from a, j and b to every task, picked once: looking
            # each entry up through a branch on the node's kind cost 2.5x the whole update
            row_a = dist[a] if a >= 0 else to_start[i]
            row_b = dist[b] if b >= 0 else to_end[i]
            row_j = dist[j]
            for t in range(k):
                if not left[t]:
                    continue
                dj = row_j[t]
                c1 = row_a[t] + dj - aj
                c2 = dj + row_b[t] - jb
                if where[i, t] == w:  # its cheapest edge is gone
                    # every other edge costs at least the old cheapest: a new edge below it
                    # is the cheapest of all, as a scan would find; else scan them all
                    if c1 <= c2 and c1 < extra[i, t]:
                        extra[i, t] = c1
                    elif c2 < c1 and c2 < extra[i, t]:
                        extra[i, t], where[i, t] = c2, w + 1
                    else:
                        extra[i, t], where[i, t] = _best_edge(
                            paths[i], legs[i], counts[i], i, t, dist, to_start, to_end
                        )
                    continue
                if where[i, t] > w:
                    where[i, t] += 1
                if c1 < extra[i, t] or (c1 == extra[i, t] and w < where[i, t]):
                    extra[i, t], where[i, t] = c1, w
                if c2 < extra[i, t] or (c2 == extra[i, t] and w + 1 < where[i, t]):
                    extra[i, t], where[i, t] = c2, w + 1
    return paths, counts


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
    starts = np.ascontiguousarray(starts, dtype=np.float64).reshape(-1, 2)
    ends = np.ascontiguousarray(ends, dtype=np.float64).reshape(-1, 2)
    tasks = np.ascontiguousarray(tasks, dtype=np.float64).reshape(-1, 2)
    links = np.ascontiguousarray(links, dtype=np.bool_)
    paths, counts = _auction(starts, ends, tasks, links)
    return [paths[i, : counts[i]].tolist() for i in range(len(starts))]


@dataclass(frozen=True)
class CBBA(Policy):
    """Bundle auction over the ego robot and the robots it hears, on the tasks the ego knows.

    The ego robot runs the whole auction for its group (it knows their positions and depots
    from their messages) and keeps its own bundle; its neighbours run theirs, over the same
    merged knowledge, and so reach the same split where their views agree.

    A robot heads on to the task it was heading to while that task stays in its bundle: the bundles
    of robots at the edge of each other's range can alternate step by step, and with them the
    bundle's first task (at (10, 100), ``comm_radius`` 0.3, seed 6, a robot swung between two plans
    0.05 from four of its tasks until the run's time limit).

    Parameters
    ----------
    sticky
        Past awards stand: tasks whose newest known claim (``RobotView.claims``, plans
        are claims) is a robot outside the group stay out of the auction, unless that leaves
        the ego robot nothing, when it bids on every task it knows. Without it (``False``) two
        robots at the edge of each other's radio range can trade the same tasks forever: each
        contact gives a task to one, each parting, re-auctioned alone, to the other, which
        walks them back into contact (measured: a run that never ended, every task done).
    """

    sticky: bool = True
    name: ClassVar[str] = "cbba"
    uses_neighbours: ClassVar[bool] = True
    stateless: ClassVar[bool] = True

    def plan(self, view: RobotView) -> np.ndarray:
        return _heading_on(view, view.task_ids[self._rows(view)])

    def _rows(self, view: RobotView) -> np.ndarray:
        """The ego robot's bundle, indices into the view's tasks in visiting order."""
        if self.sticky and view.claims is not None:
            group = np.concatenate([[view.robot], view.neighbour_ids])
            outside = (view.claims >= 0) & ~np.isin(view.claims, group)
            if outside.any():
                rows = np.flatnonzero(~outside)
                mine = rows[self._bundle(view, rows)] if len(rows) else rows
                if len(mine):
                    return mine
        return self._bundle(view, np.arange(len(view.task_ids)))

    def _bundle(self, view: RobotView, rows: np.ndarray) -> np.ndarray:
        """The ego robot's bundle from the auction over the view's tasks ``rows``, as indices
        into ``rows`` in visiting order."""
        m = len(view.neighbour_ids)
        starts = np.concatenate([view.position[None], view.neighbour_positions])
        ends = np.concatenate([view.depot[None], view.neighbour_depots])
        links = np.ones((m + 1, m + 1), dtype=bool)
        links[1:, 1:] = view.neighbour_links
        paths = auction(starts, ends, view.task_positions[rows], links)
        return np.array(paths[0], dtype=np.int64)


def _heading_on(view: RobotView, plan: np.ndarray) -> np.ndarray:
    """``plan`` (task ids) with the task the robot was heading to first, if it holds it."""
    if len(view.plan) == 0 or len(plan) < 2 or plan[0] == view.plan[0]:
        return plan
    here = np.flatnonzero(plan == view.plan[0])
    if len(here) == 0:
        return plan
    return np.concatenate([plan[here], np.delete(plan, here)])
