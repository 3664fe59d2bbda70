"""Routers: valid permutations, honest lengths, edge cases, optimality on tiny problems."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from halo_vrp.errors import HaloError
from halo_vrp.routing import (
    ExactRouter,
    LKHRouter,
    NumbaRouter,
    ORToolsRouter,
    get_router,
    route_allocation,
)
from halo_vrp.routing.batch import path_lengths

ROUTERS = [
    NumbaRouter(),
    NumbaRouter(kicks=20),
    ExactRouter(),
    ORToolsRouter(guided_local_search=False),
    ORToolsRouter(time_limit=0.05),
    LKHRouter(runs=1),
]


def _batch(rng, b, n, closed, counts=None):
    tasks = rng.random((b, n, 2))
    starts = rng.random((b, 2))
    ends = starts.copy() if closed else rng.random((b, 2))
    counts = rng.integers(0, n + 1, size=b) if counts is None else np.asarray(counts)
    return starts, ends, tasks, counts


def _brute_force(start, end, pts):
    best = np.inf
    for perm in itertools.permutations(range(len(pts))):
        path = np.concatenate([start[None], pts[list(perm)], end[None]])
        best = min(best, np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return best


@pytest.mark.parametrize("router", ROUTERS, ids=lambda r: f"{r.name}-{r}")
@pytest.mark.parametrize("closed", [True, False])
def test_router_returns_permutations_and_true_lengths(router, closed):
    rng = np.random.default_rng(0)
    starts, ends, tasks, counts = _batch(rng, 24, 9, closed)
    counts[:4] = [0, 1, 2, 9]
    order, length = router.route(starts, ends, tasks, counts)
    assert order.shape == (24, 9) and order.dtype == np.int64
    assert length.shape == (24,) and length.dtype == np.float64
    for g, c in enumerate(counts):
        assert sorted(order[g, :c]) == list(range(c))
        assert (order[g, c:] == -1).all()
    np.testing.assert_allclose(length, path_lengths(starts, ends, tasks, counts, order))


@pytest.mark.parametrize("router", ROUTERS, ids=lambda r: f"{r.name}-{r}")
def test_router_edge_counts(router):
    starts = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    ends = np.array([[5.0, 5.0], [0.0, 0.0], [3.0, 0.0], [0.0, 0.0]])
    tasks = np.zeros((4, 2, 2))
    tasks[1, 0] = [3.0, 4.0]
    tasks[2] = [[2.0, 0.0], [1.0, 0.0]]  # best visits row 1 first
    tasks[3] = [[1.0, 0.0], [0.0, 1.0]]
    order, length = router.route(starts, ends, tasks, np.array([0, 1, 2, 2]))
    assert (order[0] == -1).all() and length[0] == 0.0  # an idle robot travels nothing
    assert order[1].tolist() == [0, -1] and length[1] == pytest.approx(10.0)
    assert order[2].tolist() == [1, 0] and length[2] == pytest.approx(3.0)
    assert length[3] == pytest.approx(2.0 + np.sqrt(2.0))


def test_empty_batch():
    order, length = NumbaRouter().route(
        np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 3, 2)), np.zeros(0, dtype=int)
    )
    assert order.shape == (0, 3) and length.shape == (0,)


@pytest.mark.parametrize("closed", [True, False])
def test_numba_is_optimal_on_tiny_problems(closed):
    rng = np.random.default_rng(1)
    starts, ends, tasks, counts = _batch(rng, 60, 7, closed, counts=np.tile([3, 4, 5, 6, 7], 12))
    _, length = NumbaRouter().route(starts, ends, tasks, counts)
    for g, c in enumerate(counts):
        best = _brute_force(starts[g], ends[g], tasks[g, :c])
        assert length[g] <= best * (1 + 0.03)  # rare misses, never large
    exact = ExactRouter().route(starts, ends, tasks, counts)[1]
    for g in range(len(counts)):
        assert exact[g] == pytest.approx(_brute_force(starts[g], ends[g], tasks[g, : counts[g]]))
    assert np.mean(length / exact - 1) < 0.002


@pytest.mark.parametrize("closed", [True, False])
def test_numba_gap_small_against_exact(closed):
    rng = np.random.default_rng(2)
    starts, ends, tasks, counts = _batch(rng, 300, 10, closed, counts=np.full(300, 10))
    counts[::3] = 8
    _, exact = ExactRouter().route(starts, ends, tasks, counts)
    _, length = NumbaRouter().route(starts, ends, tasks, counts)
    assert (length >= exact - 1e-9).all()
    assert np.mean(length / exact - 1) < 0.005


def test_numba_kicks_help_on_larger_tours():
    rng = np.random.default_rng(3)
    starts, ends, tasks, counts = _batch(rng, 8, 60, True, counts=np.full(8, 60))
    plain = NumbaRouter(kicks=0).route(starts, ends, tasks, counts)[1]
    kicked = NumbaRouter().route(starts, ends, tasks, counts)[1]
    assert (kicked <= plain + 1e-12).all() and kicked.mean() < plain.mean()


def test_numba_same_seed_same_result():
    rng = np.random.default_rng(4)
    batch = _batch(rng, 16, 40, False)
    first = NumbaRouter(seed=7).route(*batch)
    second = NumbaRouter(seed=7).route(*batch)
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[1], second[1])


def test_numba_scales_with_coordinates():
    rng = np.random.default_rng(5)
    starts, ends, tasks, counts = _batch(rng, 10, 30, True, counts=np.full(10, 30))
    unit = NumbaRouter().route(starts, ends, tasks, counts)
    big = NumbaRouter().route(starts * 1e4, ends * 1e4, tasks * 1e4, counts)
    np.testing.assert_array_equal(unit[0], big[0])
    np.testing.assert_allclose(big[1], unit[1] * 1e4)


def test_exact_refuses_large_problems():
    with pytest.raises(HaloError, match="at most 12"):
        ExactRouter().route(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 13, 2)), [13])


@pytest.mark.parametrize(
    "bad",
    [
        dict(counts=np.array([3])),  # more than n
        dict(counts=np.array([-1])),
        dict(tasks=np.zeros((1, 2, 3))),
        dict(starts=np.zeros((2, 2))),
    ],
)
def test_bad_batches_raise(bad):
    args = dict(starts=np.zeros((1, 2)), ends=np.zeros((1, 2)), tasks=np.zeros((1, 2, 2)))
    args["counts"] = np.array([2])
    args.update(bad)
    with pytest.raises(HaloError):
        NumbaRouter().route(args["starts"], args["ends"], args["tasks"], args["counts"])


def test_get_router():
    assert isinstance(get_router("numba"), NumbaRouter)
    assert isinstance(get_router("exact"), ExactRouter)
    assert isinstance(get_router("ortools"), ORToolsRouter)
    assert isinstance(get_router("lkh"), LKHRouter)
    with pytest.raises(HaloError, match="exact, lkh, numba, ortools"):
        get_router("nope")


def test_bad_parameters_raise():
    with pytest.raises(HaloError):
        NumbaRouter(kicks=-1)
    with pytest.raises(HaloError):
        ORToolsRouter(time_limit=0)


def test_route_allocation_round_trip():
    rng = np.random.default_rng(6)
    b, n, m = 3, 25, 4
    tasks = rng.random((b, n, 2))
    assign = rng.integers(0, m, size=(b, n))
    assign[0] = 0  # one robot with everything, the others idle
    starts = rng.random((b, m, 2))
    ends = rng.random((b, m, 2))
    lengths, routes = route_allocation(NumbaRouter(), tasks, assign, starts, ends)
    assert lengths.shape == (b, m)
    for bi in range(b):
        seen = np.concatenate(routes[bi])
        assert sorted(seen.tolist()) == list(range(n))
        for i, route in enumerate(routes[bi]):
            assert (assign[bi, route] == i).all()
            path = np.concatenate([starts[bi, i][None], tasks[bi, route], ends[bi, i][None]])
            expect = np.linalg.norm(np.diff(path, axis=0), axis=1).sum() if len(route) else 0.0
            assert lengths[bi, i] == pytest.approx(expect)
