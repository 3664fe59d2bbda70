"""The polish's iterated local search, compiled: ruin, recreate, descend, accept.

``_ils`` runs a chunk of steps between two readings of the clock (``halo_vrp.baselines.polish``
drives it). Each step takes a task and some of its nearest tasks out (``_ruin``: half the time
a task of the longest route), inserts them again where they lengthen a route least without
passing the makespan (``_recreate``), descends (``halo_vrp.baselines._moves.local_search``) and
keeps the result under a threshold that shrinks over the budget.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.baselines._moves import EPS, dist, local_search, randint, refresh, route_time, uniform
from halo_vrp.kernels import kernel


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
