"""``solve``'s default, the anytime solve: its start per depot layout, its budget modes."""

from __future__ import annotations

import numpy as np
import pytest

from halo_vrp import HaloError, Instance, generate
from halo_vrp.baselines import solve_sweep
from halo_vrp.solve import HALO_START_BELOW_ROBOTS, default_method, halo_start, solve


def _routes(solution) -> list[list[int]]:
    return [r.tolist() for r in solution.routes]


def test_the_default_is_anytime_from_halo_with_one_depot_and_a_small_fleet():
    inst = generate(60, 4, seed=3)
    assert halo_start(inst) and default_method(inst) == "anytime"
    start = solve(inst, "halo", seed=1)
    sol = solve(inst, seed=1, iterations=200)
    assert sol.method == f"{start.method}+polish"
    assert sorted(t for r in sol.routes for t in r) == list(range(60))
    assert sol.makespan() <= start.makespan()  # the polish never makes the start worse
    assert sol.makespan() == pytest.approx(max(inst.route_time(i, r) for i, r in
                                               enumerate(sol.routes)))  # fmt: skip


@pytest.mark.parametrize(
    "inst",
    [
        generate(80, 5, seed=4, depot="per-robot"),
        generate(80, HALO_START_BELOW_ROBOTS, seed=4),  # one depot, a large fleet
    ],
)
def test_other_layouts_start_from_the_sweeps_first_pass(inst):
    assert not halo_start(inst)
    sol = solve(inst, iterations=100)
    assert sol.method == "sweep-1pass+polish"
    first_pass = solve_sweep(inst, rotations=1, passes=1)
    assert sol.makespan() <= first_pass.makespan()
    sol.validate()


def test_same_seed_and_iterations_same_routes():
    inst = generate(70, 3, seed=5, depot="uniform")
    a, b = (solve(inst, seed=7, iterations=150) for _ in range(2))
    assert _routes(a) == _routes(b)
    c = solve(inst, seed=8, iterations=150)
    assert c.makespan() <= solve(inst, "halo", seed=8).makespan()


def test_a_budget_too_small_for_the_decode_starts_from_the_sweeps_first_pass():
    inst = generate(100, 5, seed=6)
    assert solve(inst, time_limit_s=0.5).method == solve(inst, "halo").method + "+polish"
    sol = solve(inst, time_limit_s=1e-6)
    assert sol.method == "sweep-1pass"  # and no time was left to polish
    sol.validate()


def test_a_time_budget_must_be_positive_and_iterations_non_negative():
    inst = generate(10, 2, seed=0)
    with pytest.raises(HaloError, match="time limit"):
        solve(inst, time_limit_s=0)
    with pytest.raises(HaloError, match="iterations"):
        solve(inst, iterations=-1)


def test_asymmetric_costs_default_to_ortools_and_anytime_refuses_them():
    costs = np.array([[0, 1, 9], [9, 0, 1], [1, 9, 0]], float)
    inst = Instance(np.zeros((2, 2)), np.zeros((1, 2)), 1, costs=costs)
    assert default_method(inst) == "ortools"
    with pytest.raises(HaloError, match="symmetric"):
        solve(inst, "anytime")


@pytest.mark.parametrize("speeds", [[1.0, 2.0], [2.0, 1.0]])
def test_halo_gives_the_fast_robot_more_tasks(speeds):
    # four tasks 5 from the depot, a quarter turn apart; by hand over the splits: the slow
    # robot (speed 1) takes one (10), the fast one (speed 2) the other three round the
    # square's three sides, (5 + 5 sqrt 2 + 5 sqrt 2 + 5) / 2 = 5 + 5 sqrt 2 = 12.07; two each
    # costs the slow robot 10 + 5 sqrt 2 = 17.07, all four on the fast one 15.6
    tasks = np.array([[5, 0], [0, 5], [-5, 0], [0, -5]], float)
    inst = Instance(tasks, np.zeros((1, 2)), 2, speeds=speeds)
    optimum = 5 + 5 * np.sqrt(2)
    solution = solve(inst, "halo")
    assert solution.makespan() == pytest.approx(optimum)
    fast = int(np.argmax(speeds))
    assert len(solution.routes[fast]) == 3
