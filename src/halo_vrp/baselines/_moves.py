"""Compiled route-state primitives and moves for the min-max local search in ``polish``.

Nodes are numbered: tasks ``0 .. N - 1``, then robot ``r``'s start at ``N + r``, its end at
``N + M + r``. The costs are a tuple ``cost = (xy, matrix, inv_scale, inv_speed, service)``:

- ``xy``: ``(N + 2M, 2)`` coordinates, the travel cost being their distance times
  ``inv_scale``; or ``matrix``: ``(N + 2M, N + 2M)`` travel costs already scaled (then ``xy``
  is empty, and ``matrix`` is empty otherwise);
- ``inv_speed``: ``(M,)``, one over each robot's speed; ``service``: ``(N + 2M,)``, each
  node's service time (0 at starts and ends), in the scaled unit.

A route's time is its travel over its robot's speed plus its tasks' service times. The route
state is a set of arrays shared by every function here:

- ``seq``: ``(M, N + 2)``: route ``r`` is ``seq[r, 0 .. size[r] + 1]``, its start and end node
  bracketing its tasks at positions ``1 .. size[r]``.
- ``size``: ``(M,)``; ``cum``: ``(M, N + 2)``, travel from the start to each position;
  ``scum``: ``(M, N + 2)``, service of the tasks up to each position; ``length``: ``(M,)``, the
  route time (0 for an empty route: the robot stays home, even when start and end differ;
  ``cum[r, size[r] + 1]`` is always the start-to-end travel);
  ``route_of``, ``pos``: ``(N,)``, where each task is (``-1`` while removed).
- ``touched``: ``(M,)`` bool, set on every route a move changes, so callers copy only those.

A move between two routes is accepted when it improves the pair's sorted lengths
lexicographically: the longer of the two gets shorter, or it stays and their sum drops. Each
accepted move lowers the sorted vector of all route lengths, so the makespan never grows and the
search ends.
"""

from __future__ import annotations

import math

import numpy as np

from halo_vrp.kernels import kernel

EPS = 1e-10
FULL_SCAN = 40  # routes up to this many tasks are searched pair by pair, larger ones by neighbours


@kernel(inline="always")
def dist(cost, a, b):
    """Travel cost from node ``a`` to node ``b`` (scaled)."""
    matrix = cost[1]
    if matrix.shape[0] > 0:
        return matrix[a, b]
    xy = cost[0]
    dx = xy[a, 0] - xy[b, 0]
    dy = xy[a, 1] - xy[b, 1]
    return math.sqrt(dx * dx + dy * dy) * cost[2]


@kernel(inline="always")
def route_time(cost, r, travel, service):
    """Time of robot ``r`` on a route of ``travel`` and ``service``."""
    return travel * cost[3][r] + service


@kernel()
def randint(rng, n):
    """Uniform integer in ``[0, n)`` from a 64-bit LCG whose state is ``rng[0]`` (wraps)."""
    s = rng[0] * 6364136223846793005 + 1442695040888963407
    rng[0] = s
    return ((s >> 33) & 0x7FFFFFFF) % n


@kernel()
def uniform(rng):
    return randint(rng, 1 << 30) / float(1 << 30)


@kernel()
def refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r):
    """Recompute route ``r``'s prefix sums, time and task index after any edit."""
    s = size[r]
    service = cost[4]
    cum[r, 0] = 0.0
    scum[r, 0] = 0.0
    for p in range(1, s + 2):
        cum[r, p] = cum[r, p - 1] + dist(cost, seq[r, p - 1], seq[r, p])
        scum[r, p] = scum[r, p - 1] + service[seq[r, p]]
        if p <= s:
            t = seq[r, p]
            route_of[t] = r
            pos[t] = p
    length[r] = route_time(cost, r, cum[r, s + 1], scum[r, s]) if s > 0 else 0.0
    touched[r] = True


@kernel(inline="always")
def accepts(old_a, old_b, new_a, new_b, top):
    """Gain of a two-route move, or a value <= 0 when the pair-lexicographic rule refuses it.

    A move that shortens the longer route of the pair is ranked by the blend
    ``2 * (max shortened) + total saved``. One whose blend is negative (a task sent to an idle
    robot far away, or to a fast one) is accepted only when the pair holds the makespan route,
    of time ``top``, and then ranks after every positive blend. Pass ``top = inf`` to refuse
    those: in the iterated search they lengthen the pair for a lower makespan that the next
    perturbation undoes, and make each step about twice as slow.
    """
    om = max(old_a, old_b)
    nm = max(new_a, new_b)
    saved = old_a + old_b - new_a - new_b
    if nm < om - EPS:
        blend = 2.0 * (om - nm) + saved
        if blend > 0:
            return blend + EPS
        if om >= top - EPS:
            return EPS * (1.0 + (om - nm) / (om + EPS))
        return -1.0
    if nm <= om and saved > EPS:
        return saved
    return -1.0


@kernel()
def _copy_back(seq, r, buf, n):
    for p in range(n):
        seq[r, p] = buf[p]


@kernel()
def inter_task(
    u, cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, empties, buf, buf2,
    push,
):  # fmt: skip
    """Apply the best improving move taking task ``u`` to another route; return it or -1.

    Candidates: relocate the segment of 1-3 tasks starting at ``u`` next to one of ``u``'s
    ``k`` nearest tasks ``v`` in another route (both sides, both orientations) or into an empty
    route; swap ``u`` with ``v`` or a neighbour of ``v``; 2-opt* joining ``u`` and ``v`` (tails
    exchanged, each route keeping its own end depot). Travel is summed first, then turned
    into each route's time. ``push``: also accept moves that lower the makespan at any cost
    of total time (``accepts``).
    """
    svc = cost[4]
    top = length.max() if push else np.inf
    a = route_of[u]
    pu = pos[u]
    sa = size[a]
    la = length[a]
    ea = seq[a, sa + 1]
    best = 0.0
    kind = -1
    bb = -1
    p1 = 0
    p2 = 0
    p3 = 0
    for kk in range(k + len(empties)):
        if kk < k:
            v = knn[u, kk]
            b = route_of[v]
            if b == a or b < 0:
                continue
            pv = pos[v]
        else:
            b = empties[kk - k]
            if size[b] != 0:
                continue
            v = -1
            pv = 1
        sb = size[b]
        lb = length[b]
        # relocate a segment u .. seq[a, pu + l - 1]
        for ln in range(1, 4):
            kend = pu + ln - 1
            if kend > sa:
                break
            pp = seq[a, pu - 1]
            nn = seq[a, kend + 1]
            last = seq[a, kend]
            internal = cum[a, kend] - cum[a, pu]
            moved = scum[a, kend] - scum[a, pu - 1]  # the segment's service
            na = 0.0
            if sa - ln > 0:
                na = cum[a, sa + 1] - dist(cost, pp, u) - dist(cost, last, nn) + dist(cost, pp, nn)
                na = route_time(cost, a, na - internal, scum[a, sa] - moved)
            for gi in range(2 if v >= 0 else 1):
                g = pv + gi
                x = seq[b, g - 1]
                y = seq[b, g]
                base = cum[b, sb + 1] - dist(cost, x, y) + internal
                for rev in range(2):
                    if rev == 0:
                        nb = base + dist(cost, x, u) + dist(cost, last, y)
                    else:
                        nb = base + dist(cost, x, last) + dist(cost, u, y)
                    nb = route_time(cost, b, nb, scum[b, sb] + moved)
                    gain = accepts(la, lb, na, nb, top)
                    if gain > best:
                        best = gain
                        kind = 0
                        bb = b
                        p1 = ln
                        p2 = g
                        p3 = rev
        if v < 0:
            continue
        # swap u with v, or with the task before or after v
        ap = seq[a, pu - 1]
        an = seq[a, pu + 1]
        for off in range(-1, 2):
            j = pv + off
            if j < 1 or j > sb:
                continue
            w = seq[b, j]
            bp = seq[b, j - 1]
            bn = seq[b, j + 1]
            na = cum[a, sa + 1] - dist(cost, ap, u) - dist(cost, u, an) + dist(cost, ap, w)
            na = route_time(cost, a, na + dist(cost, w, an), scum[a, sa] - svc[u] + svc[w])
            nb = cum[b, sb + 1] - dist(cost, bp, w) - dist(cost, w, bn) + dist(cost, bp, u)
            nb = route_time(cost, b, nb + dist(cost, u, bn), scum[b, sb] - svc[w] + svc[u])
            gain = accepts(la, lb, na, nb, top)
            if gain > best:
                best = gain
                kind = 1
                bb = b
                p1 = j
        # 2-opt*, u then v: a' = a[..pu] + b[pv..sb] + ea, b' = b[..pv-1] + a[pu+1..sa] + eb
        eb = seq[b, sb + 1]
        na = cum[a, pu] + dist(cost, u, v) + cum[b, sb] - cum[b, pv] + dist(cost, seq[b, sb], ea)
        na = route_time(cost, a, na, scum[a, pu] + scum[b, sb] - scum[b, pv - 1])
        x = seq[b, pv - 1]
        nb = 0.0
        if pv - 1 + sa - pu > 0:
            if pu < sa:
                nb = cum[b, pv - 1] + dist(cost, x, seq[a, pu + 1]) + cum[a, sa] - cum[a, pu + 1]
                nb += dist(cost, seq[a, sa], eb)
            else:
                nb = cum[b, pv - 1] + dist(cost, x, eb)
            nb = route_time(cost, b, nb, scum[b, pv - 1] + scum[a, sa] - scum[a, pu])
        gain = accepts(la, lb, na, nb, top)
        if gain > best:
            best = gain
            kind = 2
            bb = b
            p1 = pv
        # 2-opt*, v then u: b' = b[..pv] + a[pu..sa] + eb, a' = a[..pu-1] + b[pv+1..sb] + ea
        nb = cum[b, pv] + dist(cost, v, u) + cum[a, sa] - cum[a, pu] + dist(cost, seq[a, sa], eb)
        nb = route_time(cost, b, nb, scum[b, pv] + scum[a, sa] - scum[a, pu - 1])
        x = seq[a, pu - 1]
        na = 0.0
        if pu - 1 + sb - pv > 0:
            if pv < sb:
                na = cum[a, pu - 1] + dist(cost, x, seq[b, pv + 1]) + cum[b, sb] - cum[b, pv + 1]
                na += dist(cost, seq[b, sb], ea)
            else:
                na = cum[a, pu - 1] + dist(cost, x, ea)
            na = route_time(cost, a, na, scum[a, pu - 1] + scum[b, sb] - scum[b, pv])
        gain = accepts(la, lb, na, nb, top)
        if gain > best:
            best = gain
            kind = 3
            bb = b
            p1 = pv
    if kind < 0:
        return -1
    b = bb
    sb = size[b]
    if kind == 0:
        ln, g, rev = p1, p2, p3
        n = 0
        for p in range(g):
            buf[n] = seq[b, p]
            n += 1
        for q in range(ln):
            buf[n] = seq[a, pu + q] if rev == 0 else seq[a, pu + ln - 1 - q]
            n += 1
        for p in range(g, sb + 2):
            buf[n] = seq[b, p]
            n += 1
        _copy_back(seq, b, buf, n)
        size[b] = sb + ln
        for p in range(pu + ln, sa + 2):
            seq[a, p - ln] = seq[a, p]
        size[a] = sa - ln
    elif kind == 1:
        w = seq[b, p1]
        seq[a, pu] = w
        seq[b, p1] = u
    else:
        if kind == 2:
            ca, pa, cb, pb = a, pu, b, p1  # route ca keeps ..pa and takes cb's tail from pb
        else:
            ca, pa, cb, pb = b, p1, a, pu
        sca = size[ca]
        scb = size[cb]
        n = 0
        for p in range(pa + 1):
            buf[n] = seq[ca, p]
            n += 1
        for p in range(pb, scb + 1):
            buf[n] = seq[cb, p]
            n += 1
        buf[n] = seq[ca, sca + 1]
        n += 1
        m2 = 0
        for p in range(pb):
            buf2[m2] = seq[cb, p]
            m2 += 1
        for p in range(pa + 1, sca + 1):
            buf2[m2] = seq[ca, p]
            m2 += 1
        buf2[m2] = seq[cb, scb + 1]
        m2 += 1
        _copy_back(seq, ca, buf, n)
        _copy_back(seq, cb, buf2, m2)
        size[ca] = n - 2
        size[cb] = m2 - 2
    refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, a)
    refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, b)
    return b


@kernel()
def intra_route(r, cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, buf):
    """2-opt and or-opt (segments of 1-3, both orientations) on route ``r`` to a local optimum.

    Returns whether the route changed.
    """
    changed = False
    improved = True
    while improved:
        improved = False
        s = size[r]
        full = s <= FULL_SCAN
        for i in range(1, s + 1):
            u = seq[r, i]
            ncand = s if full else k
            for c in range(ncand):
                if full:
                    j = c + 1
                    if j == i:
                        continue
                else:
                    v = knn[u, c]
                    if route_of[v] != r:
                        continue
                    j = pos[v]
                lo = min(i, j)
                hi = max(i, j)
                # 2-opt joining u and v through their successors: reverse lo+1 .. hi
                if hi > lo + 1:
                    x1 = seq[r, lo]
                    x2 = seq[r, lo + 1]
                    y1 = seq[r, hi]
                    y2 = seq[r, hi + 1]
                    delta = dist(cost, x1, y1) + dist(cost, x2, y2) - dist(cost, x1, x2)
                    delta -= dist(cost, y1, y2)
                    if delta < -EPS:
                        _reverse(seq, r, lo + 1, hi)
                        improved = True
                        break
                    # ... and through their predecessors: reverse lo .. hi-1
                    x1 = seq[r, lo - 1]
                    x2 = seq[r, lo]
                    y1 = seq[r, hi - 1]
                    y2 = seq[r, hi]
                    delta = dist(cost, x1, y1) + dist(cost, x2, y2) - dist(cost, x1, x2)
                    delta -= dist(cost, y1, y2)
                    if delta < -EPS:
                        _reverse(seq, r, lo, hi - 1)
                        improved = True
                        break
                if _or_opt(r, i, j, cost, seq, size, buf):
                    improved = True
                    break
            if improved:
                refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r)
                changed = True
                break
    return changed


@kernel()
def _reverse(seq, r, i, j):
    while i < j:
        t = seq[r, i]
        seq[r, i] = seq[r, j]
        seq[r, j] = t
        i += 1
        j -= 1


@kernel(inline="always")
def _or_opt(r, i, j, cost, seq, size, buf):
    """Move the segment of 1-3 tasks starting at position ``i`` next to position ``j``.

    Inlined: it runs once per candidate pair, and a call with the cost tuple costs about as
    much as its arithmetic (a polish step at 1,173 tasks: 1.85 s inlined, 2.2 s called).
    """
    s = size[r]
    for ln in range(1, 4):
        kend = i + ln - 1
        if kend > s:
            return False
        if i <= j <= kend:
            return False
        pp = seq[r, i - 1]
        nn = seq[r, kend + 1]
        f = seq[r, i]
        last = seq[r, kend]
        removed = dist(cost, pp, nn) - dist(cost, pp, f) - dist(cost, last, nn)
        for g in (j, j + 1):
            if not (g <= i - 1 or g >= kend + 2):
                continue
            x = seq[r, g - 1]
            y = seq[r, g]
            base = removed - dist(cost, x, y)
            for rev in range(2):
                if rev == 0:
                    delta = base + dist(cost, x, f) + dist(cost, last, y)
                else:
                    delta = base + dist(cost, x, last) + dist(cost, f, y)
                if delta < -EPS:
                    n = 0
                    if g <= i - 1:
                        for p in range(g):
                            buf[n] = seq[r, p]
                            n += 1
                        n = _put_segment(seq, r, i, ln, rev, buf, n)
                        for p in range(g, i):
                            buf[n] = seq[r, p]
                            n += 1
                        for p in range(kend + 1, s + 2):
                            buf[n] = seq[r, p]
                            n += 1
                    else:
                        for p in range(i):
                            buf[n] = seq[r, p]
                            n += 1
                        for p in range(kend + 1, g):
                            buf[n] = seq[r, p]
                            n += 1
                        n = _put_segment(seq, r, i, ln, rev, buf, n)
                        for p in range(g, s + 2):
                            buf[n] = seq[r, p]
                            n += 1
                    _copy_back(seq, r, buf, n)
                    return True
    return False


@kernel()
def _put_segment(seq, r, i, ln, rev, buf, n):
    for q in range(ln):
        buf[n] = seq[r, i + q] if rev == 0 else seq[r, i + ln - 1 - q]
        n += 1
    return n


@kernel()
def empty_routes(size):
    ne = 0
    for r in range(len(size)):
        if size[r] == 0:
            ne += 1
    out = np.empty(ne, np.int64)
    ne = 0
    for r in range(len(size)):
        if size[r] == 0:
            out[ne] = r
            ne += 1
    return out


@kernel()
def local_search(
    cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, active, rng, buf, buf2,
    push, order, cursor, max_tasks,
):  # fmt: skip
    """Descend with inter-route and intra-route moves from the tasks flagged in ``active``
    (``push``: see ``inter_task``), examining at most ``max_tasks`` of them; ``True`` when no
    task is left active (a local optimum).

    Routes flagged in ``touched`` are first brought to an intra-route optimum; every route a move
    changes gets its tasks flagged again, so a search run to its end leaves no active task.
    The tasks are examined in passes, each over the active ones in a random order: ``order``
    ``(N,)`` holds the pass and ``cursor`` ``(2,)`` its next position and its end, so that a
    call with what an earlier one left goes on where it stopped, and a descent split over calls
    makes the same moves as one call.
    """
    m = len(size)
    n_tasks = len(route_of)
    for r in range(m):
        if touched[r]:
            intra_route(r, cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, buf)
    empties = empty_routes(size)
    examined = 0
    while examined < max_tasks:
        if cursor[0] >= cursor[1]:
            cnt = 0
            for t in range(n_tasks):
                if active[t]:
                    order[cnt] = t
                    cnt += 1
            if cnt == 0:
                cursor[:] = 0
                return True
            for i in range(cnt - 1, 0, -1):  # shuffle so that no task order is favoured
                j = randint(rng, i + 1)
                tmp = order[i]
                order[i] = order[j]
                order[j] = tmp
            cursor[0] = 0
            cursor[1] = cnt
        u = order[cursor[0]]
        cursor[0] += 1
        if not active[u]:
            continue
        examined += 1
        a = route_of[u]
        b = inter_task(
            u, cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, empties,
            buf, buf2, push,
        )  # fmt: skip
        if b < 0:
            active[u] = False
            continue
        for r in (a, b):
            intra_route(r, cost, seq, size, cum, scum, length, route_of, pos, touched, knn, k, buf)
            for p in range(1, size[r] + 1):
                active[seq[r, p]] = True
        if len(empties) > 0 or size[a] == 0 or size[b] == 0:
            empties = empty_routes(size)
    return False
