"""The default router: farthest insertion, 2-opt and or-opt, iterated with kicks, compiled by numba.

Problems of a batch run in parallel, a few chunks per thread. Inside a problem the nodes
are numbered ``0`` (start), ``1..c`` (tasks) and ``c + 1`` (end); the path is an array
``tour`` of length ``c + 2`` whose first and last entries never move, so one code path serves
open paths and closed tours (``start == end``: the end nodes coincide, the path is a tour).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.kernels import kernel, num_threads, prange
from halo_vrp.routing.batch import check_batch

_LCG_MUL = 6364136223846793005
_LCG_INC = 1442695040888963407


@kernel(fastmath=True)
def _rand(state: np.ndarray, k: int) -> int:
    """Uniform integer in ``[0, k)`` from a per-problem LCG (``state`` has shape ``(1,)``).

    A private generator keeps results independent of which thread runs which problem.
    """
    state[0] = state[0] * _LCG_MUL + _LCG_INC  # int64 wraps around, as wanted
    return ((state[0] >> 33) & 0x7FFFFFFF) % k


@kernel(fastmath=True)
def _distances(pts: np.ndarray, d: np.ndarray) -> None:
    """Fill ``d`` (shape ``(m, m)``) with the Euclidean distances of ``pts`` (shape ``(m, 2)``)."""
    m = pts.shape[0]
    for i in range(m):
        d[i, i] = 0.0
        for j in range(i + 1, m):
            dx = pts[i, 0] - pts[j, 0]
            dy = pts[i, 1] - pts[j, 1]
            v = np.sqrt(dx * dx + dy * dy)
            d[i, j] = v
            d[j, i] = v


@kernel(fastmath=True)
def _neighbours(d: np.ndarray, k: int, nbr: np.ndarray, dist: np.ndarray) -> bool:
    """Fill ``nbr[:m, :k]`` with candidate neighbours of every node; whether rows are sorted.

    With ``k >= m - 1`` every other node is a candidate and the rows are left unsorted (sorting
    costs more than it saves on small problems). Otherwise each row holds the ``k`` nearest,
    nearest first, by a bounded insertion sort: O(m k) worst case, not a full sort per row.
    """
    m = d.shape[0]
    if k >= m - 1:
        for a in range(m):
            for t in range(m - 1):
                nbr[a, t] = t if t < a else t + 1
        return False
    for a in range(m):
        filled = 0
        for c in range(m):
            if c == a:
                continue
            dc = d[a, c]
            if filled == k and dc >= dist[k - 1]:
                continue
            j = filled if filled < k else k - 1
            while j > 0 and dist[j - 1] > dc:
                dist[j] = dist[j - 1]
                nbr[a, j] = nbr[a, j - 1]
                j -= 1
            dist[j] = dc
            nbr[a, j] = c
            if filled < k:
                filled += 1
    return True


@kernel(fastmath=True)
def _farthest_insertion(d, tour, nxt, near, inside) -> None:
    """Fill ``tour`` (length ``m``) by farthest insertion between the fixed start and end.

    Farthest insertion lays out the global shape first, which leaves 2-opt/or-opt less to repair
    than nearest neighbour does, at the same O(m^2) cost. ``nxt``, ``near`` and ``inside`` are
    scratch of length ``m``.
    """
    m = d.shape[0]
    end = m - 1
    nxt[0] = end
    nxt[end] = -1
    for v in range(m):
        inside[v] = False
        near[v] = min(d[v, 0], d[v, end])  # distance of each outside node to the partial path
    inside[0] = True
    inside[end] = True
    for _ in range(m - 2):
        far = -1
        best = -1.0
        for v in range(1, end):
            if not inside[v] and near[v] > best:
                best = near[v]
                far = v
        u = 0
        at = 0
        cost = np.inf
        while u != end:
            w = nxt[u]
            c = d[u, far] + d[far, w] - d[u, w]
            if c < cost:
                cost = c
                at = u
            u = w
        nxt[far] = nxt[at]
        nxt[at] = far
        inside[far] = True
        for v in range(1, end):
            if not inside[v] and d[v, far] < near[v]:
                near[v] = d[v, far]
    u = 0
    for i in range(m):
        tour[i] = u
        u = nxt[u]


@kernel(fastmath=True)
def _reverse(tour, pos, i, j) -> None:
    """Reverse ``tour[i..j]`` in place, keeping ``pos`` its inverse."""
    while i < j:
        a = tour[i]
        b = tour[j]
        tour[i] = b
        pos[b] = i
        tour[j] = a
        pos[a] = j
        i += 1
        j -= 1


@kernel(fastmath=True)
def _push(queue, queued, ht, v) -> None:
    """Append node ``v`` to the circular work queue (``ht``: head, tail) unless it waits there."""
    if not queued[v]:
        queued[v] = True
        queue[ht[1]] = v
        ht[1] = ht[1] + 1 if ht[1] + 1 < queue.shape[0] else 0


@kernel(fastmath=True)
def _move_segment(tour, pos, i, seg_len, q, rev) -> None:
    """Move ``tour[i : i + seg_len]`` (at most 3 nodes) between positions ``q`` and ``q + 1``."""
    s0 = tour[i]
    s1 = tour[i + 1] if seg_len > 1 else 0
    s2 = tour[i + 2] if seg_len > 2 else 0
    if q < i:  # shift tour[q+1 .. i-1] right by seg_len
        for t in range(i - 1, q, -1):
            v = tour[t]
            tour[t + seg_len] = v
            pos[v] = t + seg_len
        start = q + 1
    else:  # shift tour[i+seg_len .. q] left by seg_len
        for t in range(i + seg_len, q + 1):
            v = tour[t]
            tour[t - seg_len] = v
            pos[v] = t - seg_len
        start = q - seg_len + 1
    for t in range(seg_len):
        src = seg_len - 1 - t if rev else t
        v = s0 if src == 0 else (s1 if src == 1 else s2)
        tour[start + t] = v
        pos[v] = start + t


@kernel(fastmath=True)
def _local_search(d, nbr, srt, tour, pos, eps, queue, queued, ht) -> float:
    """Apply 2-opt and or-opt moves at queued nodes until none improves; the total gain.

    A node ``a`` taken from the queue is checked for the first improving move that creates an
    edge from ``a`` to one of its candidate neighbours ``c``:

    - 2-opt, pruned to ``d(a, c) < d(a, succ a)`` (or ``pred``): every improving 2-opt move
      passes that test at one of its endpoints;
    - or-opt of a segment of 1..3 nodes with ``a`` at an end, placed with ``a`` next to ``c``
      in either orientation, pruned to ``d(a, c)`` below the saving of removing the segment.

    The endpoints of every changed edge go back in the queue. Evaluation is written out in this
    one function on purpose: calls with array arguments cost reference counting, which was most
    of the time on ten-task tours.
    """
    gain = 0.0
    last = tour.shape[0] - 1
    k = nbr.shape[1]
    n_slots = queue.shape[0]
    while ht[0] != ht[1]:
        a = queue[ht[0]]
        ht[0] = ht[0] + 1 if ht[0] + 1 < n_slots else 0
        queued[a] = False
        p = pos[a]
        moved = False
        for direction in range(2):
            # direction 0: new edges (a, c), (succ a, succ c); 1: (a, c), (pred a, pred c)
            if (direction == 0 and p == last) or (direction == 1 and p == 0):
                continue
            step = 1 if direction == 0 else -1
            b = tour[p + step]
            dab = d[a, b]
            for t in range(k):
                c = nbr[a, t]
                dac = d[a, c]
                if dac >= dab:
                    if srt:
                        break
                    continue
                q = pos[c]
                if c == b or q + step < 0 or q + step > last:
                    continue
                e = tour[q + step]
                delta = dac + d[b, e] - dab - d[c, e]
                if delta < -eps:
                    lo = min(p, q)
                    hi = max(p, q)
                    if direction == 0:
                        _reverse(tour, pos, lo + 1, hi)
                    else:
                        _reverse(tour, pos, lo, hi - 1)
                    _push(queue, queued, ht, a)
                    _push(queue, queued, ht, b)
                    _push(queue, queued, ht, c)
                    _push(queue, queued, ht, e)
                    gain -= delta
                    moved = True
                    break
            if moved:
                break
        if moved or p == 0 or p == last:
            continue
        for seg_len in range(1, 4):
            for side in range(2 if seg_len > 1 else 1):
                # side 0: a is the segment's first node; 1: its last
                i = p if side == 0 else p - seg_len + 1
                j = i + seg_len - 1
                if i < 1 or j >= last:
                    continue
                s1 = tour[i]
                s2 = tour[j]
                prv = tour[i - 1]
                nxt = tour[j + 1]
                removed = d[prv, s1] + d[s2, nxt] - d[prv, nxt]
                if removed <= eps:
                    continue
                for t in range(k):
                    c = nbr[a, t]
                    if d[a, c] >= removed:
                        if srt:
                            break
                        continue
                    qc = pos[c]
                    if i <= qc <= j:
                        continue
                    for where in range(2):
                        # where 0: c is the left node u of the gap; 1: its right node v
                        q = qc if where == 0 else qc - 1
                        if q < 0 or q >= last or (i - 1 <= q <= j):
                            continue
                        u = tour[q]
                        v = tour[q + 1]
                        rev = (side == 1) if where == 0 else (side == 0)
                        if rev:
                            added = d[u, s2] + d[s1, v] - d[u, v]
                        else:
                            added = d[u, s1] + d[s2, v] - d[u, v]
                        delta = added - removed
                        if delta < -eps:
                            _move_segment(tour, pos, i, seg_len, q, rev)
                            _push(queue, queued, ht, s1)
                            _push(queue, queued, ht, s2)
                            _push(queue, queued, ht, prv)
                            _push(queue, queued, ht, nxt)
                            _push(queue, queued, ht, u)
                            _push(queue, queued, ht, v)
                            gain -= delta
                            moved = True
                            break
                    if moved:
                        break
                if moved:
                    break
            if moved:
                break
    return gain


@kernel(fastmath=True)
def _double_bridge(d, tour, pos, state, max_seg, queue, queued, ht) -> float:
    """Swap two adjacent random segments, ``A B C D -> A C B D``; the length added.

    This is a double bridge with short segments, so that repairing it stays local and cheap on
    long paths; the start and end never move.
    """
    c = tour.shape[0] - 2
    len1 = 1 + _rand(state, max_seg)
    len2 = 1 + _rand(state, max_seg)
    while len1 + len2 > c:
        if len1 > len2:
            len1 -= 1
        else:
            len2 -= 1
    p1 = 1 + _rand(state, c - len1 - len2 + 1)
    p2 = p1 + len1
    p3 = p2 + len2
    a_last, b_first, b_last = tour[p1 - 1], tour[p1], tour[p2 - 1]
    c_first, c_last, d_first = tour[p2], tour[p3 - 1], tour[p3]
    added = (
        d[a_last, c_first]
        + d[c_last, b_first]
        + d[b_last, d_first]
        - d[a_last, b_first]
        - d[b_last, c_first]
        - d[c_last, d_first]
    )
    _reverse(tour, pos, p1, p3 - 1)  # A rev(C) rev(B) D ...
    _reverse(tour, pos, p1, p1 + len2 - 1)  # ... then each block back to its own orientation
    _reverse(tour, pos, p1 + len2, p3 - 1)
    for v in (a_last, b_first, b_last, c_first, c_last, d_first):
        _push(queue, queued, ht, v)
    return added


@kernel(fastmath=True)
def _path_length(d, tour) -> float:
    total = 0.0
    for i in range(tour.shape[0] - 1):
        total += d[tour[i], tour[i + 1]]
    return total


@kernel(fastmath=True)
def _solve_one(d, eps, kicks, max_seg, k_nb, seed, out, fbuf, ibuf, bbuf) -> float:
    """Route one problem of costs ``d`` (shape ``(m, m)``, ``m = c + 2``: start, tasks, end).

    Writes the task order (0-based task indices) to ``out[:c]`` and returns the length; moves
    must gain more than ``eps``. ``fbuf``, ``ibuf`` and ``bbuf`` are scratch reused across
    problems: float of length ``>= 2 * m``, int of length ``>= m * k_nb + 5 * m + 1``, bool of
    length ``>= 2 * m``.
    """
    m = d.shape[0]
    c = m - 2
    k = min(k_nb, m - 1)
    near = fbuf[:m]
    dist = fbuf[m : 2 * m]
    nbr = ibuf[: m * k].reshape((m, k))
    off = m * k
    tour = ibuf[off : off + m]
    pos = ibuf[off + m : off + 2 * m]
    best = ibuf[off + 2 * m : off + 3 * m]
    nxt = ibuf[off + 3 * m : off + 4 * m]
    queue = ibuf[off + 4 * m : off + 5 * m + 1]  # one spare slot: full and empty must differ
    queued = bbuf[:m]
    inside = bbuf[m : 2 * m]
    if c == 1:
        out[0] = 0
        return d[0, 1] + d[1, 2]
    srt = _neighbours(d, k, nbr, dist)
    _farthest_insertion(d, tour, nxt, near, inside)
    for i in range(m):
        pos[tour[i]] = i
        queued[i] = False
    ht = np.zeros(2, dtype=np.int64)
    for v in range(m):
        _push(queue, queued, ht, v)
    length = _path_length(d, tour) - _local_search(d, nbr, srt, tour, pos, eps, queue, queued, ht)
    if kicks > 0 and c >= 4:
        state = np.array([seed * -7046029254386353131 + 12345], dtype=np.int64)
        best[:] = tour
        best_len = length
        for _ in range(kicks):
            length += _double_bridge(d, tour, pos, state, max_seg, queue, queued, ht)
            length -= _local_search(d, nbr, srt, tour, pos, eps, queue, queued, ht)
            if length < best_len - eps:
                best_len = length
                best[:] = tour
            else:
                tour[:] = best
                for i in range(m):
                    pos[tour[i]] = i
                length = best_len
    for i in range(c):
        out[i] = tour[i + 1] - 1
    return _path_length(d, tour)


@kernel(fastmath=True)
def _costs_of(g, c, starts, ends, tasks, costs, nodes, pts_buf, d) -> float:
    """Fill ``d`` (``(c + 2, c + 2)``) with problem ``g``'s costs; the moves' ``eps``.

    Coordinates (``costs`` empty): Euclidean distances of start, tasks and end. A matrix:
    ``costs`` between the nodes ``nodes[g, :c + 2]`` (start, tasks, end).
    """
    m = c + 2
    if costs.shape[0] > 0:
        top = 0.0
        for i in range(m):
            a = nodes[g, i]
            for j in range(m):
                d[i, j] = costs[a, nodes[g, j]]
            top = max(top, d[0, i])
        return 1e-12 * max(top, 1e-300)
    pts = pts_buf[:m]
    pts[0] = starts[g]
    pts[1 : c + 1] = tasks[g, :c]
    pts[c + 1] = ends[g]
    _distances(pts, d)
    span = 0.0
    for i in range(m):
        span = max(span, abs(pts[i, 0] - pts[0, 0]), abs(pts[i, 1] - pts[0, 1]))
    return 1e-12 * max(span, 1e-300)  # moves must beat rounding noise, at any coordinate scale


@kernel(fastmath=True)
def _route_chunk(
    ch, n_chunks, starts, ends, tasks, costs, nodes, counts, kicks, kicks_per_task,
    kick_min_tasks, max_kicks, k_nb, seed, order, length,
):  # fmt: skip
    """Route problems ``ch, ch + n_chunks, ...`` of the batch into ``order`` and ``length``.

    Problems are dealt out round-robin to a few chunks per thread, each with its own scratch:
    allocating per problem cost as much as routing a ten-task tour.
    """
    b = counts.shape[0]
    m_max = 0
    for g in range(ch, b, n_chunks):
        m_max = max(m_max, counts[g] + 2)
    dbuf = np.empty(m_max * m_max)
    fbuf = np.empty(2 * m_max)
    ibuf = np.empty(m_max * min(k_nb, m_max) + 5 * m_max + 1, dtype=np.int64)
    bbuf = np.empty(2 * m_max, dtype=np.bool_)
    pts_buf = np.empty((m_max, 2))
    for g in range(ch, b, n_chunks):
        c = counts[g]
        if c == 0:
            continue
        d = dbuf[: (c + 2) * (c + 2)].reshape((c + 2, c + 2))
        eps = _costs_of(g, c, starts, ends, tasks, costs, nodes, pts_buf, d)
        if kicks >= 0:
            k = kicks
        elif c < kick_min_tasks:
            k = 0
        else:
            k = min(max_kicks, int(kicks_per_task * c))
        max_seg = max(1, min(50, c // 3))
        length[g] = _solve_one(d, eps, k, max_seg, k_nb, seed + g, order[g], fbuf, ibuf, bbuf)


@kernel(parallel=True, fastmath=True)
def _route_batch(starts, ends, tasks, costs, nodes, counts, width, kicks, kicks_per_task,
                 kick_min_tasks, max_kicks, k_nb, seed, n_chunks):  # fmt: skip
    """The batch's routes and lengths, chunks in parallel (``_route_chunk``)."""
    b = counts.shape[0]
    order = np.full((b, width), -1, dtype=np.int64)
    length = np.zeros(b)
    for ch in prange(n_chunks):
        _route_chunk(ch, n_chunks, starts, ends, tasks, costs, nodes, counts, kicks, kicks_per_task,
                     kick_min_tasks, max_kicks, k_nb, seed, order, length)  # fmt: skip
    return order, length


@kernel(
    fastmath=True,
    signature="Tuple((i8[:, ::1], f8[::1]))(f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], "
    "i8[:, ::1], i8[::1], i8, i8, f8, i8, i8, i8, i8, i8)",
)
def _route_batch_serial(starts, ends, tasks, costs, nodes, counts, width, kicks, kicks_per_task,
                        kick_min_tasks, max_kicks, k_nb, seed, n_chunks):  # fmt: skip
    """``_route_batch`` on the calling thread alone: no thread pool is woken."""
    b = counts.shape[0]
    order = np.full((b, width), -1, dtype=np.int64)
    length = np.zeros(b)
    for ch in range(n_chunks):
        _route_chunk(ch, n_chunks, starts, ends, tasks, costs, nodes, counts, kicks, kicks_per_task,
                     kick_min_tasks, max_kicks, k_nb, seed, order, length)  # fmt: skip
    return order, length


@dataclass(frozen=True)
class NumbaRouter:
    """Batched single-robot router: farthest insertion, 2-opt + or-opt, iterated local search.

    Every problem is built by farthest insertion and improved by 2-opt and or-opt (segments of
    1 to 3 tasks, both orientations) over candidate-neighbour lists with a work queue, the start
    and end fixed; then ``kicks`` rounds of a short-segment double bridge followed by local
    search, keeping the best path. Problems run in parallel over the batch. Memory is
    O(c^2) per problem (a distance matrix), meant for up to a few thousand tasks.

    Parameters
    ----------
    kicks
        Iterated-local-search rounds per problem; ``None`` (default) scales them with the task
        count ``c``: none below ``kick_min_tasks`` tasks, else
        ``min(max_kicks, kicks_per_task * c)``.
    kicks_per_task, kick_min_tasks, max_kicks
        The scaling used when ``kicks`` is ``None``. Defaults: on ten-task tours 2-opt + or-opt
        alone is within about 0.15 % of optimal and kicks would triple the time; at 100 tasks
        two kicks per task bring a tour within about 0.1 % of LKH.
    neighbours
        Candidate-list length; problems of at most ``neighbours`` tasks search the full 2-opt
        and or-opt neighbourhoods.
    seed
        Seed of the kicks; problem ``b`` of a batch uses ``seed + b``. Same seed, same routes,
        whatever the number of threads.
    """

    kicks: int | None = None
    kicks_per_task: float = 2.0
    kick_min_tasks: int = 11
    max_kicks: int = 5000
    neighbours: int = 12
    seed: int = 0
    name: ClassVar[str] = "numba"

    def __post_init__(self) -> None:
        if self.kicks is not None and self.kicks < 0:
            raise HaloError(f"kicks must be non-negative, got {self.kicks}")
        if self.kicks_per_task < 0 or self.max_kicks < 0:
            raise HaloError("kicks_per_task and max_kicks must be non-negative")
        if self.neighbours < 1:
            raise HaloError(f"neighbours must be at least 1, got {self.neighbours}")

    def route(
        self, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Order each problem's tasks; see ``halo_vrp.routing.base.Router``."""
        starts, ends, tasks, counts = check_batch(starts, ends, tasks, counts)
        no_costs, no_nodes = np.zeros((0, 0)), np.zeros((0, 0), np.int64)
        return self._run(starts, ends, tasks, no_costs, no_nodes, counts, tasks.shape[1])

    def route_costs(
        self,
        costs: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
        tasks: np.ndarray,
        counts: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``route`` under a symmetric cost matrix: nodes instead of coordinates.

        Parameters
        ----------
        costs
            Shape ``(V, V)``: travel costs between nodes, symmetric.
        starts, ends
            Shape ``(B,)``, int: each path's first and last node.
        tasks
            Shape ``(B, n)``, int, padded: problem ``b``'s task nodes are ``tasks[b, :counts[b]]``.
        counts
            Shape ``(B,)``, int.

        Returns
        -------
        order, length
            As ``route``: ``order`` indexes ``tasks[b]``.
        """
        costs = np.ascontiguousarray(costs, dtype=np.float64)
        starts, ends, counts = (np.asarray(a, dtype=np.int64) for a in (starts, ends, counts))
        tasks = np.asarray(tasks, dtype=np.int64)
        b, n = tasks.shape
        if b and (counts.min() < 0 or counts.max() > n):
            raise HaloError(f"counts must lie in [0, {n}]")
        nodes = np.zeros((b, n + 2), np.int64)
        nodes[:, 0] = starts
        nodes[:, 1 : n + 1] = tasks
        nodes[np.arange(b), counts + 1] = ends
        empty = np.zeros((0, 2))
        return self._run(empty, empty, np.zeros((0, 0, 2)), costs, nodes, counts, n)

    def _run(self, starts, ends, tasks, costs, nodes, counts, width):
        # one thread (threads.pools, or NUMBA_NUM_THREADS=1): the serial kernel, whose result
        # is the same, without waking numba's thread pool
        threads = num_threads()
        kernel = _route_batch if threads > 1 else _route_batch_serial
        # writable C arrays: numba compiles a kernel again for read-only arrays (an instance's
        # are), which cost a solve 50 ms inside its budget after a warm-up on other arrays
        starts, ends, tasks, costs, nodes, counts = (
            np.require(a, requirements=("C", "W"))
            for a in (starts, ends, tasks, costs, nodes, counts)
        )
        return kernel(
            starts,
            ends,
            tasks,
            costs,
            nodes,
            counts,
            int(width),
            -1 if self.kicks is None else int(self.kicks),
            float(self.kicks_per_task),
            int(self.kick_min_tasks),
            int(self.max_kicks),
            int(self.neighbours),
            int(self.seed),
            max(1, min(len(counts), 4 * threads)),
        )
