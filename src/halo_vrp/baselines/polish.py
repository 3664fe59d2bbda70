"""Min-max local search that polishes any solution within a budget of time or of steps.

A descent with inter-route moves (relocate of 1-3 tasks, swap, 2-opt*) accepted under the
pair-lexicographic rule of ``halo_vrp.baselines._moves``, and intra-route 2-opt and or-opt,
all restricted to each task's nearest tasks. The rest of the budget goes to an iterated local
search (``halo_vrp.baselines._ils``): remove a task (half the time from the longest route) and
its nearest tasks, reinsert them where they lengthen a route least without passing the makespan,
descend again, and keep the result under a threshold that shrinks to zero over the budget.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.baselines._ils import _ils
from halo_vrp.baselines._moves import local_search, refresh
from halo_vrp.budget import Budget
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution

# The compiled searches run in slices of a 50th of the budget between readings of the clock,
# and no slice is shorter than this: a call costs about 30 us, and thinner slices lost more to
# the calls than a late stop costs (docs/design.md, "The polish keeps to its budget").
MIN_SLICE_S = 1e-3


def ruin_size(num_tasks: int) -> int:
    """The polish's largest perturbation: half the tasks, at most 20.

    Few robots on few tasks leave their start's basin only by moving many tasks at once: at
    1 s, ruins of ``N // 2`` instead of ``N // 8`` found eil51's best known split with 5 robots
    (4 seeds of 4 against 1) and lowered the seed-3333 means at m = 2 and 3 by 0.1-0.6 %
    (``docs/design.md``, "The polish's ruins")."""
    return min(20, max(2, num_tasks // 2))


def short_ruin_size(num_tasks: int) -> int:
    """The perturbation of a search held to a few hundred steps (the online joint plans, the
    roster prior, ``polish-rh``): up to an eighth of the tasks, so that each step stays cheap."""
    return min(20, max(2, num_tasks // 8))


def polish(
    solution: Solution,
    budget: Budget | None = None,
    seed: int = 0,
    neighbours: int = 12,
    max_removed: int | None = None,
    threshold: float = 0.01,
) -> Solution:
    """Improve a solution's makespan by min-max local search.

    Parameters
    ----------
    solution
        Any valid solution; it is not modified.
    budget
        Time (``Budget.seconds``; default: 1 s from now) or ruin-and-recreate steps
        (``Budget.steps``: the result depends only on the seed and their number). Under a
        deadline the descents run in calls of about a 50th of the time left (at least
        ``MIN_SLICE_S``) and the iterated search in chunks as long, each started within the
        budget, but for the last descent's first pass over the tasks, which the searches leave
        time for at the first descent's pace.
    seed
        Seeds the move order and the perturbations.
    neighbours
        Moves join each task to this many of its nearest tasks.
    max_removed
        Largest number of tasks one perturbation takes out (default ``ruin_size(N)``;
        searches of a few hundred steps take ``short_ruin_size(N)``).
    threshold
        A perturbed state is kept when its makespan (plus 1 % of the mean route length) exceeds
        the kept one by less than this share, shrinking linearly to zero over the budget.

    Returns
    -------
    Solution
        Valid, with a makespan no larger than the input's.
    """
    solution.validate()
    search = _Search(solution, Budget.seconds(1.0) if budget is None else budget, seed,
                     neighbours, max_removed, threshold)  # fmt: skip
    if search.n == 0:
        return Solution(solution.instance, [r.copy() for r in solution.routes])
    settled = search.first_descent()
    free_pass = search.iterate(settled)
    result = search.finish(free_pass)
    result.validate()
    if result.makespan() > solution.makespan():
        return Solution(solution.instance, [r.copy() for r in solution.routes])
    return result


class _Search:
    """One polish's state: the routes as the compiled moves hold them, and the budget's pace.

    Under a deadline the clock is read between calls into compiled code (which cannot read
    it); ``span`` is the time the budget left when the polish began, and the threshold and the
    slices are fractions of it.
    """

    def __init__(self, solution, budget, seed, neighbours, max_removed, threshold) -> None:
        self.t_start = time.perf_counter()
        self.span = budget.left()  # None: a budget of steps
        self.iterations = budget.iterations
        self.threshold = threshold
        self.instance = inst = solution.instance
        self.n, self.m = n, m = inst.num_tasks, inst.num_robots
        if n == 0:
            return
        qmax = max_removed if max_removed is not None else ruin_size(n)
        self.qmax = max(1, min(qmax, n))
        width = min(n - 1, max(neighbours, self.qmax - 1))
        self.cost, self.knn = _costs(inst, width)
        self.k = min(neighbours, width)
        self.seq = np.zeros((m, n + 2), np.int64)
        self.size = np.zeros(m, np.int64)
        self.cum = np.zeros((m, n + 2))
        self.scum = np.zeros((m, n + 2))
        self.length = np.zeros(m)
        self.route_of = np.full(n, -1, np.int64)
        self.pos = np.zeros(n, np.int64)
        self.touched = np.ones(m, np.bool_)
        for r, route in enumerate(solution.routes):
            self.seq[r, 0] = n + r
            self.seq[r, 1 : len(route) + 1] = route
            self.seq[r, len(route) + 1] = n + m + r
            self.size[r] = len(route)
            self._refresh(r)
        rng = np.array([np.random.SeedSequence(seed).generate_state(1, np.uint64)[0]], np.uint64)
        self.rng = rng.view(np.int64)
        self.buf = np.empty(n + 2, np.int64)
        self.buf2 = np.empty(n + 2, np.int64)
        self.active = np.ones(n, np.bool_)
        self.order = np.empty(n, np.int64)
        self.cursor = np.zeros(2, np.int64)
        self.per_task = None  # seconds per task examined by a descent, over the first one's calls
        self.spent, self.examined = 0.0, 0
        # the compiled searches run for about this long between clock readings
        self.time_slice = None if self.span is None else max(self.span / 50, MIN_SLICE_S)
        self.search_end = None

    def _refresh(self, r: int) -> None:
        refresh(self.cost, self.seq, self.size, self.cum, self.scum, self.length, self.route_of,
                self.pos, self.touched, r)  # fmt: skip

    def _elapsed(self) -> float:
        return time.perf_counter() - self.t_start

    def descend(self, push: bool, free_pass: bool) -> bool:
        """Descend to a local optimum; return whether it got there.

        Under a deadline the descent runs in calls of one time slice, with the clock read in
        between: one pass over the tasks of a large instance from a poor start outlasts a small
        budget. Calls go on where the last one stopped, so a descent that finishes makes the
        same moves either way. ``free_pass``: the first call is a whole pass, whatever the clock.
        """
        free, n = free_pass, self.n
        while free or self.span is None or self._elapsed() < self.span:
            if self.span is None:
                chunk = 1 << 62
            elif free:
                chunk = n
            else:
                pace = self.per_task
                chunk = 16 if pace is None else int(max(1, self.time_slice / pace))
            free = False
            tic = time.perf_counter()
            optimum = local_search(
                self.cost, self.seq, self.size, self.cum, self.scum, self.length, self.route_of,
                self.pos, self.touched, self.knn, self.k, self.active, self.rng, self.buf,
                self.buf2, push, self.order, self.cursor, chunk,
            )  # fmt: skip
            if optimum:
                return True
            if not push:  # the pace over every call: one call's varies tenfold
                self.spent += time.perf_counter() - tic
                self.examined += chunk
                self.per_task = max(self.spent / self.examined, 1e-8)
            self.touched[:] = False  # its routes are at their intra-route optimum already
        return False

    def first_descent(self) -> bool:
        """The first descent; whether it settled. Sets where the iterated search must stop."""
        tic = time.perf_counter()
        settled = self.descend(False, free_pass=False)
        if self.per_task is None:  # done within its first call
            self.per_task = (time.perf_counter() - tic) / self.n
        # the iterated search stops this long before the budget's end: the last descent's
        # first pass, which runs whatever the clock says, at the first descent's pace
        if self.span is not None:
            self.search_end = self.span - self.per_task * self.n
        return settled

    def iterate(self, settled: bool) -> bool:
        """The iterated search to its end; whether the last descent's first pass is free (there
        is time for it: the first descent ended before ``search_end``)."""
        end = self.search_end
        free_pass = settled and (end is None or self._elapsed() < end)
        self.best = (self.seq.copy(), self.size.copy(), self.length.copy())
        if self.m == 1 or (self.iterations is not None and self.iterations == 0):
            return free_pass
        cur = (self.seq.copy(), self.size.copy(), self.cum.copy(), self.scum.copy(),
               self.length.copy())  # fmt: skip
        done, chunk, per_iter = 0, 4, None
        while True:
            elapsed = self._elapsed()
            if end is not None and elapsed >= end:
                break
            if self.iterations is not None:
                if done >= self.iterations:
                    break
                chunk = min(chunk, self.iterations - done)
                prog0, step = done / self.iterations, 1.0 / self.iterations
            elif end is not None:
                step = (per_iter or 0.0) / end
                prog0 = elapsed / end
            else:
                break
            if end is not None and per_iter is not None:
                # chunks of one time slice keep the overshoot small
                chunk = int(max(1, min(chunk, (end - elapsed) / per_iter)))
            tic = time.perf_counter()
            _ils(
                self.cost, self.seq, self.size, self.cum, self.scum, self.length, self.route_of,
                self.pos, self.touched, self.knn, self.k, self.rng, self.buf, self.buf2, *cur,
                *self.best, chunk, prog0, step, self.qmax, self.threshold,
            )  # fmt: skip
            done += chunk
            per_iter = max((time.perf_counter() - tic) / chunk, 1e-7)
            if self.span is not None:
                chunk = int(max(1, min(10_000, self.time_slice / per_iter)))
            else:
                chunk = 1000
        return free_pass

    def finish(self, free_pass: bool) -> Solution:
        """A last descent from the best state, which also takes the moves that lower the
        makespan at any cost of total time (to an idle or a fast robot), which the iterated
        search refuses: its first pass runs even when the budget is spent (the searches left
        it time), since those moves matter most with speeds; after a first descent that the
        budget cut short, the clock stops it as it did that one."""
        best_seq, best_size, _ = self.best
        self.seq[:], self.size[:] = best_seq, best_size
        for r in range(self.m):
            self._refresh(r)
        self.active[:] = True
        self.cursor[:] = 0
        self.descend(True, free_pass=free_pass)
        routes = [self.seq[r, 1 : self.size[r] + 1].copy() for r in range(self.m)]
        return Solution(self.instance, routes)


def _costs(inst: Instance, width: int) -> tuple[tuple, np.ndarray]:
    """The moves' cost tuple (``halo_vrp.baselines._moves``) and every task's ``width``
    nearest tasks ``(N, width)``.

    Costs are divided by a power of two near the instance's scale, which keeps ``EPS``
    meaningful whatever its units and changes no bit of a distance but its exponent: a matrix
    of the coordinates' distances gives the same moves as the coordinates. A Euclidean
    instance keeps its coordinates (no matrix is built); an instance with a matrix has it
    gathered over the moves' nodes (tasks, starts, ends).
    """
    n, m = inst.num_tasks, inst.num_robots
    inv = 2.0 ** -np.ceil(np.log2(inst.scale))
    service = np.concatenate([inst.service_times, np.zeros(2 * m)]) * inv
    inv_speed = 1.0 / inst.robot_speeds
    if inst.euclidean:
        xy = np.concatenate([inst.tasks, inst.robot_starts, inst.robot_depots]) * inv
        cost = (xy, np.zeros((0, 0)), 1.0, inv_speed, service)
        if width == 0:
            return cost, np.zeros((n, 0), np.int64)
        d, idx = cKDTree(inst.tasks).query(inst.tasks, k=min(n, 2 * width + 1))
        d[idx == np.arange(n)[:, None]] = np.inf  # a task is not its own neighbour
        return cost, _nearest(d, idx, width)
    if not inst.symmetric:
        raise HaloError("the polish needs symmetric costs (2-opt reverses paths)")
    depot = inst.robot_depot_nodes
    nodes = np.concatenate([len(inst.depots) + np.arange(n), depot, depot])
    matrix = inst.costs[np.ix_(nodes, nodes)] * inv
    cost = (np.zeros((0, 2)), matrix, inv, inv_speed, service)
    if width == 0:
        return cost, np.zeros((n, 0), np.int64)
    near = matrix[:n, :n] + np.diag(np.full(n, np.inf))
    idx = np.argpartition(near, min(n, 2 * width + 1) - 1, axis=1)[:, : 2 * width + 1]
    return cost, _nearest(np.take_along_axis(near, idx, axis=1), idx, width)


def _nearest(d: np.ndarray, idx: np.ndarray, width: int) -> np.ndarray:
    """The ``width`` nearest of each row's candidates ``idx`` at costs ``d`` (both ``(N, C)``,
    ``C`` about twice ``width``), ties broken by index, so that equal costs give equal lists
    whether they came from coordinates or from a matrix."""
    order = np.lexsort((idx, d), axis=-1)[:, :width]
    return np.ascontiguousarray(np.take_along_axis(idx, order, axis=1), dtype=np.int64)
