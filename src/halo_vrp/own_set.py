"""The ``own-set`` load feedback of :class:`halo_vrp.model.HaloNet`, compiled by numba.

Each round takes the hard allocation greedy decoding would return now (every task to its robot
of highest price-adjusted score), estimates every robot's route length from it, and raises the
price of the robots above the mean::

    A_j   = argmax_{i in view(j)} (u_ji - b_i)
    L_i   = sum_{A_j = i} s_ji + 2 w max_{A_j = i} d_ji       w = OWN_SET_FARTHEST
    x_ri  = L_i / mean_i' L_i' - 1
    b_i  += a_r x_ri

``s_ji`` is the mean distance of task ``j`` to its two nearest tasks of the same robot (among
its ``k`` nearest; a missing one counts the ``k``-th distance), ``d_ji`` its distance from
robot ``i``: out to the farthest task and back, plus the spacing of the tasks in between.

Why numba rather than torch: the rounds are sequential (each argmax depends on the prices
before it) and their tensors are tiny, so in torch each round was some fifty operations of
fixed dispatch cost, about 1 ms per round at 100 tasks (12 rounds added 12 ms to a 13 ms
forward; compiled, they add about 0.5 ms, see benchmarks/time_load_feedback.py). No gradient
flows through the estimate (it is a function of an argmax), so computing it outside autograd
loses nothing: the kernel returns the ``x_r`` and the network subtracts ``sum_r a_r x_r``
with its learnable gains ``a_r`` in torch.
"""

from __future__ import annotations

import numba as nb
import numpy as np

OWN_SET_K = 16  # neighbours searched for a task's nearest tasks of the same robot
OWN_SET_FARTHEST = 0.73  # weight of "out to the farthest task and back" in the estimate, the
# least-squares weight of a fit of routed lengths of greedy allocations (generated instances,
# seeds 70000+); there the estimate predicts a robot's relative route length with correlation
# 0.79, against 0.45 for the sweep's linear estimate (benchmarks/load_estimate_study.py)


@nb.njit(cache=True)
def own_set_spacing(assign, nbr, nbr_d, seen, out) -> None:
    """Fill ``out`` (N,) with ``s_j A_j`` of one graph (0 for the tasks not ``seen``).

    ``assign`` (N,) int robots; ``nbr`` (N, k) int and ``nbr_d`` (N, k) float: each task's
    ``k`` nearest other tasks, nearest first, ``inf`` distance where there is none.
    """
    n, k = nbr.shape
    for j in range(n):
        out[j] = 0.0
        if not seen[j]:
            continue
        found, total, farthest = 0, 0.0, 0.0
        for t in range(k):
            d = nbr_d[j, t]
            if not np.isfinite(d):
                break
            farthest = d
            if found < 2 and assign[nbr[j, t]] == assign[j]:
                total += d
                found += 1
        out[j] = (total + (2 - found) * farthest) / 2


@nb.njit(cache=True)
def own_set_load(assign, nbr, nbr_d, dist, seen, load) -> None:
    """Fill ``load`` (M,) with ``L_i`` of one graph under ``assign`` (N,); ``dist`` (N, M)."""
    n = assign.shape[0]
    spacing = np.empty(n)
    own_set_spacing(assign, nbr, nbr_d, seen, spacing)
    far = np.zeros(load.shape[0])
    load[:] = 0.0
    for j in range(n):
        if seen[j]:
            i = assign[j]
            load[i] += spacing[j]
            far[i] = max(far[i], dist[j, i])
    load += 2 * OWN_SET_FARTHEST * far


@nb.njit(cache=True)
def own_set_rounds(u, view, nbr, nbr_d, dist, robot_mask, gains) -> np.ndarray:
    """The relative excess loads ``x`` (R, B, M) of ``R = len(gains)`` rounds (module docstring).

    ``u`` (B, N, M) scores; ``view`` (B, N, M) bool; ``nbr`` / ``nbr_d`` (B, N, k); ``dist``
    (B, N, M); ``robot_mask`` (B, M) bool; ``gains`` (R,). Padding robots get ``x = 0``.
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
        for r in range(rounds):
            for j in range(n):
                best, seen[j] = -np.inf, False
                for i in range(m):
                    if view[g, j, i] and u[g, j, i] - price[i] > best:
                        best, assign[j], seen[j] = u[g, j, i] - price[i], i, True
            own_set_load(assign, nbr[g], nbr_d[g], dist[g], seen, load)
            mean = max((load * robot_mask[g]).sum() / m_real, 1e-9)
            for i in range(m):
                if robot_mask[g, i]:
                    x[r, g, i] = load[i] / mean - 1
                    price[i] += gains[r] * x[r, g, i]
    return x
