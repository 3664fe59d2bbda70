"""Optimal routes for small problems (Held-Karp), and LKH through elkai for larger ones."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.kernels import kernel, prange
from halo_vrp.routing.batch import check_batch, path_lengths

MAX_EXACT_TASKS = 12


@kernel()
def _held_karp(pts: np.ndarray, out: np.ndarray) -> None:
    """Optimal order of the tasks ``pts[1:-1]`` between ``pts[0]`` and ``pts[-1]``.

    ``best[mask, j]``: shortest path from the start through the task set ``mask`` ending at
    task ``j``; O(2^c c^2) time, so only for ``c <= 12``.
    """
    c = pts.shape[0] - 2
    d = np.empty((c + 2, c + 2))
    for i in range(c + 2):
        for j in range(c + 2):
            d[i, j] = np.hypot(pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1])
    full = (1 << c) - 1
    best = np.full((full + 1, c), np.inf)
    parent = np.full((full + 1, c), -1, dtype=np.int64)
    for j in range(c):
        best[1 << j, j] = d[0, j + 1]
    for mask in range(1, full + 1):
        for j in range(c):
            cur = best[mask, j]
            if not (mask >> j) & 1 or cur == np.inf:
                continue
            for k in range(c):
                if (mask >> k) & 1:
                    continue
                nxt = mask | (1 << k)
                cand = cur + d[j + 1, k + 1]
                if cand < best[nxt, k]:
                    best[nxt, k] = cand
                    parent[nxt, k] = j
    last = 0
    total = np.inf
    for j in range(c):
        cand = best[full, j] + d[j + 1, c + 1]
        if cand < total:
            total = cand
            last = j
    mask = full
    for i in range(c - 1, -1, -1):
        out[i] = last
        prev = parent[mask, last]
        mask ^= 1 << last
        last = prev


@kernel(parallel=True)
def _exact_batch(starts, ends, tasks, counts):
    b, n = tasks.shape[0], tasks.shape[1]
    order = np.full((b, n), -1, dtype=np.int64)
    for g in prange(b):
        c = counts[g]
        if c == 0:
            continue
        pts = np.empty((c + 2, 2))
        pts[0] = starts[g]
        pts[1 : c + 1] = tasks[g, :c]
        pts[c + 1] = ends[g]
        _held_karp(pts, order[g])
    return order


@dataclass(frozen=True)
class ExactRouter:
    """Optimal routes by Held-Karp dynamic programming, for problems of at most 12 tasks.

    Raises ``HaloError`` when a problem has more tasks.
    """

    name: ClassVar[str] = "exact"

    def route(
        self, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Order each problem's tasks optimally; see ``halo_vrp.routing.base.Router``."""
        starts, ends, tasks, counts = check_batch(starts, ends, tasks, counts)
        if len(counts) and counts.max() > MAX_EXACT_TASKS:
            raise HaloError(
                f"exact routing handles at most {MAX_EXACT_TASKS} tasks per problem, "
                f"got {int(counts.max())}"
            )
        order = _exact_batch(starts, ends, tasks, counts)
        return order, path_lengths(starts, ends, tasks, counts, order)


def _lkh_one(pts: np.ndarray, runs: int) -> np.ndarray:
    """LKH order of the tasks ``pts[1:-1]`` between ``pts[0]`` and ``pts[-1]`` (``c >= 3``).

    An open path becomes a tour through a dummy node joined to the start and end at cost 0 and
    to every task at a cost no path can repay, so the tour must be ``dummy, start ... end``.
    """
    import elkai  # optional dependency

    c = len(pts) - 2
    closed = bool(np.array_equal(pts[0], pts[-1]))
    nodes = pts[:-1] if closed else pts
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    top = max(float(dist.max()), 1e-300)
    # elkai truncates float weights, so integers; LKH multiplies each by its precision (100) in
    # C ints, so every weight, the dummy's included, must stay below about 2e7.
    longest = 1e6 if closed else min(1e6, 2e7 / (c + 2))
    matrix = np.rint(dist * (longest / top)).astype(np.int64)
    if not closed:
        big = int(matrix.max()) * (c + 1) + 1  # above any path through the zero edges
        matrix = np.pad(matrix, ((0, 1), (0, 1)), constant_values=big)
        matrix[-1, -1] = 0
        matrix[-1, [0, c + 1]] = 0
        matrix[[0, c + 1], -1] = 0
    tour = np.asarray(elkai.DistanceMatrix(matrix.tolist()).solve_tsp(runs=runs)[:-1])
    if closed:
        tour = np.roll(tour, -int(np.argmax(tour == 0)))
        return tour[1:] - 1
    tour = np.roll(tour, -int(np.argmax(tour == c + 2)))[1:]
    if tour[0] != 0:
        tour = tour[::-1]
    if tour[0] != 0 or tour[-1] != c + 1:
        raise HaloError("LKH did not keep the start and end at the path's ends")
    return tour[1:-1] - 1


@dataclass(frozen=True)
class LKHRouter:
    """LKH (through the optional ``elkai`` package), one call per problem: near-optimal, slow.

    Parameters
    ----------
    runs
        LKH runs per problem; the best is kept.
    """

    runs: int = 10
    name: ClassVar[str] = "lkh"

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise HaloError(f"runs must be at least 1, got {self.runs}")

    def route(
        self, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Order each problem's tasks; see ``halo_vrp.routing.base.Router``."""
        starts, ends, tasks, counts = check_batch(starts, ends, tasks, counts)
        b, n = tasks.shape[:2]
        order = np.full((b, n), -1, dtype=np.int64)
        small = counts <= 3  # LKH wants a few nodes; Held-Karp is instant here
        if small.any():
            order[small] = _exact_batch(starts[small], ends[small], tasks[small], counts[small])
        for g in np.flatnonzero(~small):
            c = int(counts[g])
            pts = np.concatenate([starts[g][None], tasks[g, :c], ends[g][None]])
            order[g, :c] = _lkh_one(pts, self.runs)
        return order, path_lengths(starts, ends, tasks, counts, order)
