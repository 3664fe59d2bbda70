"""Load-feedback rounds on hard allocations, with the convex-hull route estimate, compiled.

Each round takes the hard allocation greedy decoding would return now (every task to its robot
of highest price-adjusted score), estimates every robot's route length from it, and raises the
price of the robots above the mean::

    A_j   = argmax_{i in view(j)} (u_ji - b_i)
    x_ri  = L_i / mean_i' L_i' - 1
    b_i  += a_r x_ri

A robot's load is the time its route would take: the estimated length below over its speed,
plus its tasks' service times (the network sees neither).

With ``keep_best`` the prices stop at the round whose allocation has the shortest estimated
longest route (the rounds after it get ``x = 0``): prices of a discrete allocation never settle
exactly, and the last round is seldom the best one. No router is called.

The estimate takes a robot's route out from its position, through its tasks and back to its
depot from the convex hull of those points, area ``A_i`` and perimeter ``P_i``, and its ``c_i``
tasks::

    L_i = sqrt(P_i^2 + (HULL_BHH sqrt(c_i A_i))^2)

The perimeter is what a route around few tasks costs (exact for one or two tasks), and
``HULL_BHH sqrt(c A)`` what a tour through many tasks spread over an area costs (Beardwood,
Halton and Hammersley); the root of the sum of squares passes from one to the other.

Why numba rather than torch: the rounds are sequential (each argmax depends on the prices
before it) and their tensors are tiny, so in torch each round was some fifty operations of
fixed dispatch cost, about 1 ms per round at 100 tasks. The hull is hand-written (Andrew's
monotone chain) because it runs dozens of times per decode on a handful of points per robot
inside compiled code, where scipy's Qhull cannot be called. The kernels share this file because
numba's cache keys a compiled function on its own file only: a kernel calling one from another
file would keep a stale copy of it after an edit.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.kernels import kernel

# ---- the hull estimate

HULL_BHH = 0.7124  # the Beardwood-Halton-Hammersley constant of uniform Euclidean tours; a
# one-parameter fit of HULL_BHH^2 to routed allocations (twelve generated cases, 3-50 robots,
# 50-1000 tasks, three depot modes) gives 0.510 = 0.714^2, so the constant is used as is


@kernel()
def _turn(ox, oy, ax, ay, bx, by) -> float:
    """``> 0`` when ``o -> a -> b`` turns left."""
    return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)


@kernel()
def hull_area_perimeter(xs: np.ndarray, ys: np.ndarray) -> tuple[float, float]:
    """Area and perimeter of the convex hull of the points ``(xs, ys)``, both (c,).

    Andrew's monotone chain. Fewer than three points in general position give area 0 and
    twice the segment's length as perimeter (there and back).
    """
    c = xs.shape[0]
    if c < 2:
        return 0.0, 0.0
    order = np.argsort(xs)
    for t in range(1, c):  # equal x by y (integer coordinates tie often): insertion into runs
        p, u = order[t], t - 1
        while u >= 0 and xs[order[u]] == xs[p] and ys[order[u]] > ys[p]:
            order[u + 1] = order[u]
            u -= 1
        order[u + 1] = p
    hx, hy = np.empty(2 * c), np.empty(2 * c)
    k = 0
    for t in range(c):  # lower chain
        p = order[t]
        while k >= 2 and _turn(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], xs[p], ys[p]) <= 0:
            k -= 1
        hx[k], hy[k] = xs[p], ys[p]
        k += 1
    lower = k + 1
    for t in range(c - 2, -1, -1):  # upper chain, back to the first point
        p = order[t]
        while k >= lower and _turn(hx[k - 2], hy[k - 2], hx[k - 1], hy[k - 1], xs[p], ys[p]) <= 0:
            k -= 1
        hx[k], hy[k] = xs[p], ys[p]
        k += 1
    area, perimeter = 0.0, 0.0
    for t in range(k - 1):
        area += hx[t] * hy[t + 1] - hx[t + 1] * hy[t]
        perimeter += np.sqrt((hx[t + 1] - hx[t]) ** 2 + (hy[t + 1] - hy[t]) ** 2)
    return abs(area) / 2, perimeter


@kernel()
def hull_load(assign, task_xy, robot_xy, depot_xy, seen, load) -> None:
    """Fill ``load`` (M,) with ``L_i`` of one graph under ``assign`` (N,) int robots.

    ``task_xy`` (N, 2); ``robot_xy`` / ``depot_xy`` (M, 2); only the tasks ``seen`` (N,) count.
    """
    n, m = assign.shape[0], load.shape[0]
    count = np.zeros(m, np.int64)
    for j in range(n):
        if seen[j]:
            count[assign[j]] += 1
    for i in range(m):
        xs, ys = np.empty(count[i] + 2), np.empty(count[i] + 2)
        t = 0
        for j in range(n):
            if seen[j] and assign[j] == i:
                xs[t], ys[t] = task_xy[j, 0], task_xy[j, 1]
                t += 1
        xs[t], ys[t] = robot_xy[i, 0], robot_xy[i, 1]
        xs[t + 1], ys[t + 1] = depot_xy[i, 0], depot_xy[i, 1]
        area, perimeter = hull_area_perimeter(xs, ys)
        load[i] = np.sqrt(perimeter**2 + HULL_BHH**2 * count[i] * area)


# ---- the rounds


@kernel(
    signature="f8[:, :, ::1](f4[:, :, ::1], b1[:, :, ::1], f8[:, :, ::1], f8[:, :, ::1], "
    "f8[:, :, ::1], f8[:, ::1], f8[:, ::1], b1[:, ::1], f8[::1], b1)"
)
def hull_rounds(
    u, view, task_xy, robot_xy, depot_xy, service, speed, robot_mask, gains, keep_best
) -> np.ndarray:
    """The relative excess loads ``x`` (R, B, M) of ``R = len(gains)`` rounds (module docstring).

    ``u`` (B, N, M) scores; ``view`` (B, N, M) bool; ``task_xy`` (B, N, 2), ``robot_xy`` /
    ``depot_xy`` (B, M, 2); ``service`` (B, N) each task's service time; ``speed`` (B, M) each
    robot's speed; ``robot_mask`` (B, M) bool; ``gains`` (R,). Padding robots get ``x = 0``.
    """
    rounds = gains.shape[0]
    b, n, m = u.shape
    x = np.zeros((rounds, b, m))
    assign = np.zeros(n, np.int64)
    seen = np.zeros(n, np.bool_)
    load = np.zeros(m)
    for g in range(b):
        price = np.zeros(m)
        m_real = max(1, robot_mask[g].sum())
        best, best_round = np.inf, 0
        for r in range(rounds + 1):  # the last pass only scores the final prices
            for j in range(n):
                top, seen[j] = -np.inf, False
                for i in range(m):
                    if view[g, j, i] and u[g, j, i] - price[i] > top:
                        top, assign[j], seen[j] = u[g, j, i] - price[i], i, True
            hull_load(assign, task_xy[g], robot_xy[g], depot_xy[g], seen, load)
            busy = np.zeros(m)
            for j in range(n):
                if seen[j]:
                    busy[assign[j]] += service[g, j]
            for i in range(m):
                load[i] = load[i] / speed[g, i] + busy[i]
            longest = 0.0
            for i in range(m):
                if robot_mask[g, i]:
                    longest = max(longest, load[i])
            if longest < best:
                best, best_round = longest, r
            if r == rounds:
                break
            mean = max((load * robot_mask[g]).sum() / m_real, 1e-9)
            for i in range(m):
                if robot_mask[g, i]:
                    x[r, g, i] = load[i] / mean - 1
                    price[i] += gains[r] * x[r, g, i]
        if keep_best:
            x[best_round:, g] = 0.0
    return x
