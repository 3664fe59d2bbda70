"""The classical baselines: valid solutions, bounds, determinism, units, polish never worse."""

from __future__ import annotations

import time

import numpy as np
import pytest

from halo_vrp import HaloError, Instance, Solution, generate
from halo_vrp.baselines import polish, solve_ortools, solve_sweep
from halo_vrp.budget import Budget
from halo_vrp.instance import route_length
from halo_vrp.solve import default_method, solve

CASES = {
    "centre": generate(40, 4, seed=1),
    "multi-depot": generate(40, 4, seed=2, depot="per-robot"),
    "two-depots": Instance(np.random.default_rng(3).random((30, 2)), [[0.1, 0.5], [0.9, 0.5]], 5),
    "away-from-depot": Instance(
        np.random.default_rng(4).random((25, 2)),
        [[0.5, 0.5]],
        3,
        starts=np.random.default_rng(5).random((3, 2)),
    ),
    "more-robots": generate(4, 7, seed=6),
    "one-robot": generate(15, 1, seed=7),
    "clustered": generate(40, 3, seed=8, distribution="clustered"),
}


def _check(solution: Solution) -> None:
    solution.validate()
    inst = solution.instance
    assert sorted(np.concatenate(solution.routes).tolist()) == list(range(inst.num_tasks))
    lengths = solution.route_lengths()
    for i, route in enumerate(solution.routes):
        expected = route_length(inst.robot_starts[i], inst.robot_depots[i], inst.tasks[route])
        assert lengths[i] == pytest.approx(expected)
    assert solution.makespan() >= inst.lower_bound() - 1e-9


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request) -> Instance:
    return CASES[request.param]


def test_sweep_is_valid(case):
    solution = solve_sweep(case)
    _check(solution)


def test_sweep_with_a_greedy_assignment_is_valid():
    inst = generate(300, 6, seed=4, depot="per-robot")
    _check(solve_sweep(inst, rotations=1, passes=1, exact_assignment=False))


def test_ortools_is_valid(case):
    _check(solve_ortools(case, time_limit=0.2))


def test_polish_is_valid_and_never_worse(case):
    start = solve_sweep(case)
    polished = polish(start, Budget.steps(200), seed=1)
    _check(polished)
    assert polished.makespan() <= start.makespan() + 1e-12


def test_polish_improves_a_poor_solution():
    inst = generate(60, 4, seed=9)
    rng = np.random.default_rng(0)
    owner = rng.integers(0, 4, inst.num_tasks)
    poor = Solution(inst, [rng.permutation(np.flatnonzero(owner == i)) for i in range(4)])
    polished = polish(poor, Budget.steps(100))
    _check(polished)
    assert polished.makespan() < 0.7 * poor.makespan()


def test_polish_under_a_clock_it_does_not_reach_makes_the_same_moves():
    # a clock that never runs out: the same moves as no clock
    start = solve_sweep(generate(120, 5, seed=3))
    free = polish(start, Budget.steps(40), seed=2)
    timed = polish(start, Budget(time.perf_counter() + 1e6, 40), seed=2)
    assert [r.tolist() for r in free.routes] == [r.tolist() for r in timed.routes]
    assert free.makespan() < start.makespan()


def _descend(solution: Solution, max_tasks: int) -> list[list[int]]:
    """A descent from ``solution`` in calls of at most ``max_tasks`` tasks each, as polish
    runs it under a clock."""
    from halo_vrp.baselines._moves import local_search, refresh
    from halo_vrp.baselines.polish import _costs

    inst = solution.instance
    n, m = inst.num_tasks, inst.num_robots
    cost, knn = _costs(inst, 12)
    seq, size = np.zeros((m, n + 2), np.int64), np.zeros(m, np.int64)
    cum, scum, length = np.zeros((m, n + 2)), np.zeros((m, n + 2)), np.zeros(m)
    route_of, pos, touched = np.full(n, -1, np.int64), np.zeros(n, np.int64), np.ones(m, bool)
    for r, route in enumerate(solution.routes):
        seq[r, 0], seq[r, len(route) + 1] = n + r, n + m + r
        seq[r, 1 : len(route) + 1] = route
        size[r] = len(route)
        refresh(cost, seq, size, cum, scum, length, route_of, pos, touched, r)
    rng = np.array([12345], np.int64)
    buf, buf2, order = np.empty(n + 2, np.int64), np.empty(n + 2, np.int64), np.empty(n, np.int64)
    active, cursor = np.ones(n, bool), np.zeros(2, np.int64)
    calls = 0
    while not local_search(
        cost, seq, size, cum, scum, length, route_of, pos, touched, knn, 12, active, rng, buf,
        buf2, False, order, cursor, max_tasks,
    ):  # fmt: skip
        touched[:] = False
        calls += 1
    assert calls > 0 or max_tasks > n
    return [seq[r, 1 : size[r] + 1].tolist() for r in range(m)]


def test_a_descent_split_over_calls_makes_the_same_moves_as_one_call():
    # under a clock the descents run in calls of a few tasks, each going on where the last
    # one stopped in the same pass
    start = solve_sweep(generate(120, 5, seed=3), rotations=1, passes=1)
    whole = _descend(start, 1 << 62)
    assert whole != [r.tolist() for r in start.routes]
    assert _descend(start, 7) == whole
    assert _descend(start, 1) == whole


def test_polish_leaves_its_input_alone():
    start = solve_sweep(CASES["centre"])
    before = [r.copy() for r in start.routes]
    polish(start, Budget.steps(50))
    assert all(np.array_equal(a, b) for a, b in zip(before, start.routes, strict=True))


def test_polish_keeps_an_optimal_single_task_solution():
    inst = generate(1, 3, seed=10)
    start = solve_sweep(inst)
    assert polish(start, Budget.seconds(0.05)).makespan() == pytest.approx(inst.lower_bound())


def test_same_seed_same_answer():
    inst = generate(80, 5, seed=11)
    start = solve_sweep(inst)
    again = solve_sweep(inst)
    assert all(np.array_equal(a, b) for a, b in zip(start.routes, again.routes, strict=True))
    first = polish(start, Budget.steps(300), seed=3)
    second = polish(start, Budget.steps(300), seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(first.routes, second.routes, strict=True))


def test_time_limited_polish_stops_with_a_valid_no_worse_solution():
    # only a time budget, no iteration cap: the call must end by itself (how fast is measured
    # by the offline benchmark suites, not here)
    start = solve_sweep(generate(200, 5, seed=12))
    polished = polish(start, Budget.seconds(0.3))
    polished.validate()
    assert polished.makespan() <= start.makespan() + 1e-9


@pytest.mark.parametrize("depot", ["centre", "per-robot"])
def test_tsplib_scale_coordinates(depot):
    # the polish scales costs by a power of two: units that differ by one give the same moves
    # bit for bit; other units only differ by rounding, which can steer the search elsewhere
    unit = generate(60, 4, seed=13, depot=depot)
    small_sol = polish(solve_sweep(unit), Budget.steps(200), seed=2)
    for factor, rel in ((1024.0, 1e-12), (1000.0, 0.01)):
        big = Instance(unit.tasks * factor, unit.depots * factor, 4)
        big_sol = polish(solve_sweep(big), Budget.steps(200), seed=2)
        assert big_sol.makespan() == pytest.approx(factor * small_sol.makespan(), rel=rel)
    ortools_big = solve_ortools(big, time_limit=0.2)
    _check(ortools_big)
    assert ortools_big.makespan() >= big.lower_bound() - 1e-6


def test_empty_instance():
    inst = Instance(np.zeros((0, 2)), [[0.5, 0.5]], 3)
    for solution in (solve_sweep(inst), solve_ortools(inst, 0.1)):
        solution.validate()
        assert solution.makespan() == 0.0
        assert polish(solution, Budget.seconds(0.05)).makespan() == 0.0


# Depot 0, tasks A, B, C at these symmetric costs; service 1, 0.5, 0.5; robot 0 at speed 1,
# robot 1 at speed 2. By hand, over the 8 splits: robot 0 takes {A} (4 / 1 + 1 = 5), robot 1
# {B, C} (10 / 2 + 1 = 6), makespan 6; every other split is at least 7.5. Lower bound: task B
# or C alone on robot 1, 8 / 2 + 0.5 = 4.5.
HAND = Instance(
    np.zeros((3, 2)),
    np.zeros((1, 2)),
    2,
    costs=[[0, 2, 4, 4], [2, 0, 3, 5], [4, 3, 0, 2], [4, 5, 2, 0]],
    service=[1, 0.5, 0.5],
    speeds=[1, 2],
)


def test_hand_computed_service_times_and_speeds():
    best = Solution(HAND, [[0], [1, 2]])
    np.testing.assert_allclose(best.route_lengths(), [5.0, 6.0])
    np.testing.assert_allclose(Solution(HAND, [[1, 2], [0]]).route_lengths(), [11.0, 3.0])
    assert HAND.lower_bound() == pytest.approx(4.5)
    assert solve_ortools(HAND, time_limit=0.5).makespan() == pytest.approx(6.0)
    worst = Solution(HAND, [[0, 1, 2], []])  # 11 / 1 + 2 = 13
    assert worst.makespan() == pytest.approx(13.0)
    polished = polish(worst, Budget.steps(50))
    assert polished.makespan() == pytest.approx(6.0)
    assert solve_sweep(HAND).makespan() == pytest.approx(polished.route_lengths().max())


def test_polish_on_a_matrix_equals_polish_on_its_coordinates():
    inst = generate(40, 4, seed=11, depot="uniform")
    inst = Instance(np.round(inst.tasks * 100), np.round(inst.depots * 100), 4)
    explicit = Instance(inst.tasks, inst.depots, 4, costs=inst.travel_matrix())
    a = polish(solve_sweep(inst), Budget.steps(300), seed=2)
    b = polish(solve_sweep(explicit), Budget.steps(300), seed=2)
    assert [r.tolist() for r in a.routes] == [r.tolist() for r in b.routes]
    assert a.makespan() == b.makespan()


def test_asymmetric_costs_go_to_ortools_only():
    costs = np.array([[0, 1, 9], [9, 0, 1], [1, 9, 0]], float)  # one way round is cheap
    inst = Instance(np.zeros((2, 2)), np.zeros((1, 2)), 1, costs=costs)
    assert not inst.symmetric
    solution = solve_ortools(inst, time_limit=0.2)
    assert solution.makespan() == 3.0
    with pytest.raises(HaloError, match="symmetric"):
        polish(solution, Budget.steps(5))
    with pytest.raises(HaloError, match="symmetric"):
        solve_sweep(inst)


def test_lkh_takes_a_matrix_with_service_times():
    pytest.importorskip("elkai")
    from halo_vrp.baselines.lkh_minmax import solve_lkh

    unit = Instance(HAND.tasks, HAND.depots, 2, costs=HAND.costs, service=HAND.service)
    # at one speed the best split is {A, B} (2 + 3 + 4 + 1.5 = 10.5) and {C} (8 + 0.5)
    assert solve_lkh(unit, time_limit=1).makespan() == pytest.approx(10.5)
    with pytest.raises(HaloError, match="one speed"):
        solve_lkh(HAND, time_limit=1)


def test_costs_symmetric_to_rounding_are_made_symmetric():
    # depot, then tasks at 3 and 4 along a line; one way of one pair off by 1e-12 relative
    # (shortest paths summed in another order), another by 1e-6 (a real difference)
    line = np.array([[0, 3, 4], [3, 0, 1], [4, 1, 0]], float)
    near = line.copy()
    near[1, 0] *= 1 + 1e-12
    inst = Instance(np.zeros((2, 2)), np.zeros((1, 2)), 1, costs=near)
    assert inst.symmetric and default_method(inst) == "anytime"
    np.testing.assert_array_equal(inst.costs, inst.costs.T)
    assert inst.costs[0, 1] == pytest.approx(3.0, rel=1e-12)
    # by hand: 0 -> 3 -> 4 -> 0 is 3 + 1 + 4 = 8, whichever way round
    assert solve(inst, iterations=10).solution.makespan() == pytest.approx(8.0)
    far = line.copy()
    far[1, 0] *= 1 + 1e-6
    assert not Instance(np.zeros((2, 2)), np.zeros((1, 2)), 1, costs=far).symmetric
