"""Min-max local search that polishes any solution within a time or iteration budget.

A descent with inter-route moves (relocate of 1-3 tasks, swap, 2-opt*) accepted under the
pair-lexicographic rule of ``halo_vrp.baselines._moves``, and intra-route 2-opt and or-opt,
all restricted to each task's nearest tasks. The rest of the budget goes to an iterated local
search: remove a task (half the time from the longest route) and its nearest tasks, reinsert
them where they lengthen a route least without passing the makespan, descend again, and keep the
result under a threshold that shrinks to zero over the budget.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.baselines._moves import (
    EPS,
    dist,
    local_search,
    randint,
    refresh,
    route_time,
    uniform,
)
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance, route_length
from halo_vrp.kernels import kernel
from halo_vrp.solution import Solution


@kernel()
def _ruin(cost, seq, size, cum, scum, length, route_of, pos, touched, knn, rng, qmax, removed):
    """Take a task and up to ``qmax - 1`` of its nearest tasks out; return how many."""
    m = len(size)
    n_tasks = len(route_of)
    r = np.argmax(length)
    if size[r] > 0 and uniform(rng) < 0.5:
        c = seq[r, 1 + randint(rng, size[r])]
    else:
        c = randint(rng, n_tasks)
    q = 1 + randint(rng, qmax)
    removed[0] = c
    nrem = 1
    for j in range(min(q - 1, knn.shape[1])):
        removed[nrem] = knn[c, j]
        nrem += 1
    for i in range(nrem):
        route_of[removed[i]] = -1 - route_of[removed[i]]  # marked, old route kept for compaction
    for r in range(m):
        s = size[r]
        w = 1
        for p in range(1, s + 1):
            t = seq[r, p]
            if route_of[t] >= 0:
                seq[r, w] = t
                w += 1
        if w - 1 < s:
            seq[r, w] = seq[r, s + 1]
            size[r] = w - 1
            refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r)
    for i in range(nrem):
        route_of[removed[i]] = -1
    return nrem


@kernel()
def _recreate(
    cost, seq, size, cum, scum, length, route_of, pos, touched, rng, removed, nrem, limit
):
    """Insert the removed tasks one by one, in random order, each where it costs least time.

    An insertion that would make its route take longer than ``limit`` ranks after every one
    that does not, and among those by the time it produces, so that the makespan grows last.
    """
    m = len(size)
    for i in range(nrem - 1, 0, -1):
        j = randint(rng, i + 1)
        tmp = removed[i]
        removed[i] = removed[j]
        removed[j] = tmp
    for i in range(nrem):
        t = removed[i]
        best_key = np.inf
        best_r = -1
        best_g = 1
        for r in range(m):
            s = size[r]
            for g in range(1, s + 2):
                x = seq[r, g - 1]
                y = seq[r, g]
                delta = dist(cost, x, t) + dist(cost, t, y)
                if s > 0:
                    delta -= dist(cost, x, y)
                delta = route_time(cost, r, delta, cost[4][t])
                new_len = length[r] + delta
                key = delta if new_len <= limit else 1e6 + new_len
                if key < best_key:
                    best_key = key
                    best_r = r
                    best_g = g
        r = best_r
        s = size[r]
        for p in range(s + 1, best_g - 1, -1):
            seq[r, p + 1] = seq[r, p]
        seq[r, best_g] = t
        size[r] = s + 1
        refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r)


@kernel()
def _value(length):
    return length.max() + 0.01 * length.mean()


@kernel()
def _ils(
    cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, rng, buf, buf2,
    cur_seq, cur_size, cur_cum, cur_scum, cur_length, best_seq, best_size, best_len,
    iters, prog0, prog_step, qmax, threshold,
):  # fmt: skip
    """Run ``iters`` ruin-recreate-descend steps from the accepted state ``cur_*``.

    The working arrays equal ``cur_*`` on entry and on return. ``best_*`` keep the best state
    seen (makespan, then total length).
    """
    n_tasks = len(route_of)
    m = len(size)
    removed = np.empty(n_tasks, np.int64)
    active = np.zeros(n_tasks, np.bool_)
    order = np.empty(n_tasks, np.int64)
    cursor = np.zeros(2, np.int64)  # every descent here runs to its end and leaves it at 0
    cur_val = _value(cur_length)
    for it in range(iters):
        progress = min(prog0 + it * prog_step, 1.0)
        touched[:] = False
        limit = length.max()
        nrem = _ruin(
            cost, seq, size, cum, scum, length, route_of, pos, touched, knn, rng, qmax, removed
        )
        _recreate(
            cost, seq, size, cum, scum, length, route_of, pos, touched, rng, removed, nrem, limit
        )
        active[:] = False
        for r in range(m):
            if touched[r]:
                for p in range(1, size[r] + 1):
                    active[seq[r, p]] = True
        local_search(cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, active,
                     rng, buf, buf2, False, order, cursor, 1 << 62)  # fmt: skip
        val = _value(length)
        ms = length.max()
        tot = length.sum()
        best_ms = best_len.max()
        if ms < best_ms - EPS or (ms <= best_ms and tot < best_len.sum() - EPS):
            best_seq[:, :] = seq
            best_size[:] = size
            best_len[:] = length
        if val < cur_val + threshold * (1.0 - progress) * cur_val:
            cur_val = val
            for r in range(m):
                if touched[r]:
                    cur_seq[r, :] = seq[r, :]
                    cur_size[r] = size[r]
                    cur_cum[r, :] = cum[r, :]
                    cur_scum[r, :] = scum[r, :]
                    cur_length[r] = length[r]
        else:
            for r in range(m):
                if touched[r]:
                    seq[r, :] = cur_seq[r, :]
                    size[r] = cur_size[r]
                    cum[r, :] = cur_cum[r, :]
                    scum[r, :] = cur_scum[r, :]
                    length[r] = cur_length[r]
                    for p in range(1, size[r] + 1):
                        route_of[seq[r, p]] = r
                        pos[seq[r, p]] = p


# A call into the compiled searches costs about 30 us: slices of the budget between clock
# readings are at least this long. At a 10 ms budget on seed-3333 n=100 m=5, slices of a 50th
# (0.2 ms) left 2.2469 where whole passes had given 2.2382 (100 instances); 1 ms slices give
# 2.2619 against 2.2728 for whole passes on 30 of them, run side by side.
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
    time_limit_s: float | None = 1.0,
    seed: int = 0,
    max_iterations: int | None = None,
    neighbours: int = 12,
    max_removed: int | None = None,
    threshold: float = 0.01,
) -> Solution:
    """Improve a solution's makespan by min-max local search.

    Parameters
    ----------
    solution
        Any valid solution; it is not modified.
    time_limit_s
        Wall-time budget of the whole call (``None``: no limit). The descents run in calls
        of about a 50th of it (at least 1 ms) and the iterated search in chunks as long, each
        started within the budget, but for the last descent's first pass over the tasks,
        which the searches leave time for at the first descent's pace.
    seed
        Seeds the move order and the perturbations.
    max_iterations
        Number of ruin-and-recreate steps (``None``: until the time limit). With a time limit
        of ``None`` the result depends only on the seed and this number.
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
        Valid, with a makespan no larger than the input's; ``method`` gains ``+polish`` and
        ``runtime_s`` adds this call's wall time.
    """
    t_start = time.perf_counter()
    solution.validate()
    inst = solution.instance
    n, m = inst.num_tasks, inst.num_robots
    if n == 0:
        return _relabel(solution, solution.routes, t_start)
    qmax = max_removed if max_removed is not None else ruin_size(n)
    qmax = max(1, min(qmax, n))
    width = min(n - 1, max(neighbours, qmax - 1))
    cost, knn = _costs(inst, width)
    k = min(neighbours, width)

    seq = np.zeros((m, n + 2), np.int64)
    size = np.zeros(m, np.int64)
    cum = np.zeros((m, n + 2))
    scum = np.zeros((m, n + 2))
    length = np.zeros(m)
    route_of = np.full(n, -1, np.int64)
    pos = np.zeros(n, np.int64)
    touched = np.ones(m, np.bool_)
    for r, route in enumerate(solution.routes):
        seq[r, 0] = n + r
        seq[r, 1 : len(route) + 1] = route
        seq[r, len(route) + 1] = n + m + r
        size[r] = len(route)
        refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r)
    rng = np.array([np.random.SeedSequence(seed).generate_state(1, np.uint64)[0]], np.uint64)
    rng = rng.view(np.int64)
    buf = np.empty(n + 2, np.int64)
    buf2 = np.empty(n + 2, np.int64)
    active = np.ones(n, np.bool_)

    order = np.empty(n, np.int64)
    cursor = np.zeros(2, np.int64)

    per_task = None  # seconds per task examined by a descent, over the first one's calls
    spent, examined = 0.0, 0
    # the compiled searches run for about this long between clock readings
    time_slice = None if time_limit_s is None else max(time_limit_s / 50, MIN_SLICE_S)

    def descend(push: bool, free_pass: bool) -> bool:
        # Under a time limit the descent runs in calls of one time slice, with the
        # clock read in between (numba code cannot read it): one pass over the tasks of a
        # large instance from a poor start outlasts a small budget. Calls go on where the last
        # one stopped, so a descent that finishes makes the same moves either way. Returns
        # whether it finished.
        nonlocal per_task, spent, examined
        free = free_pass
        while free or time_limit_s is None or time.perf_counter() - t_start < time_limit_s:
            if time_limit_s is None:
                chunk = 1 << 62
            elif free:
                chunk = n
            else:
                chunk = 16 if per_task is None else int(max(1, time_slice / per_task))
            free = False
            tic = time.perf_counter()
            optimum = local_search(
                cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, active, rng,
                buf, buf2, push, order, cursor, chunk,
            )  # fmt: skip
            if optimum:
                return True
            if not push:  # the pace over every call: one call's varies tenfold
                spent += time.perf_counter() - tic
                examined += chunk
                per_task = max(spent / examined, 1e-8)
            touched[:] = False  # its routes are at their intra-route optimum already
        return False

    tic = time.perf_counter()
    settled = descend(False, free_pass=False)
    if per_task is None:  # done within its first call
        per_task = (time.perf_counter() - tic) / n
    # the iterated search stops this long before the budget's end: the last descent's first
    # pass, which runs whatever the clock says, at the first descent's pace
    search_end = None if time_limit_s is None else time_limit_s - per_task * n
    # that pass is free when there is time for it: when the first descent ended before then
    free_pass = settled and (search_end is None or time.perf_counter() - t_start < search_end)

    best_seq, best_size, best_len = seq.copy(), size.copy(), length.copy()
    if m > 1 and (max_iterations is None or max_iterations > 0):
        cur = (seq.copy(), size.copy(), cum.copy(), scum.copy(), length.copy())
        done, chunk, per_iter = 0, 4, None
        while True:
            elapsed = time.perf_counter() - t_start
            if search_end is not None and elapsed >= search_end:
                break
            if max_iterations is not None:
                if done >= max_iterations:
                    break
                chunk = min(chunk, max_iterations - done)
                prog0, step = done / max_iterations, 1.0 / max_iterations
            elif search_end is not None:
                step = (per_iter or 0.0) / search_end
                prog0 = elapsed / search_end
            else:
                break
            if search_end is not None and per_iter is not None:
                # chunks of one time slice keep the overshoot small
                room = (search_end - elapsed) / per_iter
                chunk = int(max(1, min(chunk, room)))
            tic = time.perf_counter()
            _ils(
                cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, rng, buf, buf2,
                *cur, best_seq, best_size, best_len, chunk, prog0, step, qmax, threshold,
            )  # fmt: skip
            done += chunk
            per_iter = max((time.perf_counter() - tic) / chunk, 1e-7)
            if time_limit_s is not None:
                chunk = int(max(1, min(10_000, time_slice / per_iter)))
            else:
                chunk = 1000
    # A last descent from the best state also takes the moves that lower the makespan at any
    # cost of total time (to an idle or a fast robot), which the iterated search refuses: its
    # first pass runs even when the budget is spent (the searches left it time), since those
    # moves matter most with speeds; after a first descent that the budget cut short, the
    # clock stops it as it did that one.
    seq[:], size[:] = best_seq, best_size
    for r in range(m):
        refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r)
    active[:] = True
    cursor[:] = 0
    descend(True, free_pass=free_pass)
    routes = [seq[r, 1 : size[r] + 1].copy() for r in range(m)]
    result = _relabel(solution, routes, t_start)
    result.validate()
    if result.makespan() > solution.makespan():
        return _relabel(solution, solution.routes, t_start)
    return result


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


def _relabel(solution: Solution, routes: list[np.ndarray], t_start: float) -> Solution:
    return Solution(
        solution.instance,
        [np.asarray(r, np.int64).copy() for r in routes],
        method=f"{solution.method}+polish" if solution.method else "polish",
        runtime_s=solution.runtime_s + time.perf_counter() - t_start,
        seed=solution.seed,
    )


def complete_routes(inst: Instance, routes: list[list[int]], keep=()) -> list[np.ndarray]:
    """``routes`` (task indices per robot) without repeated tasks, every missing task inserted
    where the longest route grows least (ties: the least added length): a start for the polish.
    Routes in ``keep`` are left as they are. Euclidean instances (robots may be away from
    their depots, as online); an idle robot's way home counts once it gets a task."""
    seen: set[int] = {t for i in keep for t in routes[i]}
    routes = [
        list(r) if i in keep else [t for t in r if not (t in seen or seen.add(t))]
        for i, r in enumerate(routes)
    ]
    starts, ends, tasks = inst.robot_starts, inst.robot_depots, inst.tasks
    lengths = np.array(
        [route_length(starts[i], ends[i], tasks[r]) for i, r in enumerate(routes)], float
    )
    lengths[[len(r) == 0 for r in routes]] = 0.0
    for t in range(inst.num_tasks):
        if t in seen:
            continue
        best = None
        for i, r in enumerate(routes):
            if i in keep:
                continue
            path = np.concatenate([starts[i][None], tasks[r], ends[i][None]])
            a, b = path[:-1], path[1:]
            add = np.hypot(*(a - tasks[t]).T) + np.hypot(*(b - tasks[t]).T) - np.hypot(*(b - a).T)
            if not r:  # an idle robot's way home is not yet in its length
                add = add + np.hypot(*(ends[i] - starts[i]))
            k = int(np.argmin(add))
            new = lengths[i] + add[k]
            peak = max(new, max((lengths[j] for j in range(len(routes)) if j != i), default=0.0))
            if best is None or (peak, add[k]) < best[0]:
                best = ((peak, add[k]), i, k)
        _, i, k = best
        routes[i].insert(k, t)
        lengths[i] += best[0][1]
        seen.add(t)
    return [np.asarray(r, np.int64) for r in routes]
