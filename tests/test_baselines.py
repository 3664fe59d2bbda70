"""The classical baselines: valid solutions, bounds, determinism, units, polish never worse."""

from __future__ import annotations

import numpy as np
import pytest

from halo_vrp import Instance, Solution, generate
from halo_vrp.baselines import polish, solve_ortools, solve_sweep
from halo_vrp.solution import route_length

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
    assert solution.method == "sweep"


def test_ortools_is_valid(case):
    _check(solve_ortools(case, time_limit_s=0.2))


def test_polish_is_valid_and_never_worse(case):
    start = solve_sweep(case)
    polished = polish(start, time_limit_s=None, max_iterations=200, seed=1)
    _check(polished)
    assert polished.makespan() <= start.makespan() + 1e-12
    assert polished.method == "sweep+polish"


def test_polish_improves_a_poor_solution():
    inst = generate(60, 4, seed=9)
    rng = np.random.default_rng(0)
    owner = rng.integers(0, 4, inst.num_tasks)
    poor = Solution(inst, [rng.permutation(np.flatnonzero(owner == i)) for i in range(4)])
    polished = polish(poor, time_limit_s=None, max_iterations=100)
    _check(polished)
    assert polished.makespan() < 0.7 * poor.makespan()


def test_polish_leaves_its_input_alone():
    start = solve_sweep(CASES["centre"])
    before = [r.copy() for r in start.routes]
    polish(start, time_limit_s=None, max_iterations=50)
    assert all(np.array_equal(a, b) for a, b in zip(before, start.routes, strict=True))


def test_polish_keeps_an_optimal_single_task_solution():
    inst = generate(1, 3, seed=10)
    start = solve_sweep(inst)
    assert polish(start, time_limit_s=0.05).makespan() == pytest.approx(inst.lower_bound())


def test_same_seed_same_answer():
    inst = generate(80, 5, seed=11)
    start = solve_sweep(inst, seed=3)
    again = solve_sweep(inst, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(start.routes, again.routes, strict=True))
    first = polish(start, time_limit_s=None, max_iterations=300, seed=3)
    second = polish(start, time_limit_s=None, max_iterations=300, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(first.routes, second.routes, strict=True))


def test_time_limited_polish_stops_with_a_valid_no_worse_solution():
    # only a time budget, no iteration cap: the call must end by itself (how fast is measured
    # by the offline benchmark suites, not here)
    start = solve_sweep(generate(200, 5, seed=12))
    polished = polish(start, time_limit_s=0.3)
    polished.validate()
    assert polished.makespan() <= start.makespan() + 1e-9


@pytest.mark.parametrize("depot", ["centre", "per-robot"])
def test_tsplib_scale_coordinates(depot):
    unit = generate(60, 4, seed=13, depot=depot)
    big = Instance(unit.tasks * 1000.0, unit.depots * 1000.0, 4)
    small_sol = polish(solve_sweep(unit), time_limit_s=None, max_iterations=200, seed=2)
    big_sol = polish(solve_sweep(big), time_limit_s=None, max_iterations=200, seed=2)
    assert big_sol.makespan() == pytest.approx(1000.0 * small_sol.makespan(), rel=1e-6)
    ortools_big = solve_ortools(big, time_limit_s=0.2)
    _check(ortools_big)
    assert ortools_big.makespan() >= big.lower_bound() - 1e-6


def test_empty_instance():
    inst = Instance(np.zeros((0, 2)), [[0.5, 0.5]], 3)
    for solution in (solve_sweep(inst), solve_ortools(inst, 0.1)):
        solution.validate()
        assert solution.makespan() == 0.0
        assert polish(solution, time_limit_s=0.05).makespan() == 0.0
