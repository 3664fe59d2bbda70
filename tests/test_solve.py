"""``solve``'s default, the anytime solve: its start per depot layout, its budget modes; the
options and their TOML file; the result record."""

from __future__ import annotations

import json

import numpy as np
import pytest

from halo_vrp import HaloError, Instance, generate
from halo_vrp.baselines import solve_sweep
from halo_vrp.baselines.anytime import HALO_START_BELOW_ROBOTS, halo_start
from halo_vrp.budget import Budget
from halo_vrp.methods import METHODS, default_method
from halo_vrp.options import SolveOptions
from halo_vrp.solve import solve


def _routes(solution) -> list[list[int]]:
    return [r.tolist() for r in solution.routes]


def test_the_default_is_anytime_from_halo_with_one_depot_and_a_small_fleet():
    inst = generate(60, 4, seed=3)
    assert halo_start(inst) and default_method(inst) == "anytime"
    start = solve(inst, "halo", seed=1)
    result = solve(inst, seed=1, iterations=200)
    sol = result.solution
    assert result.method == f"{start.method}+polish"
    assert sorted(t for r in sol.routes for t in r) == list(range(60))
    assert sol.makespan() <= start.solution.makespan()  # the polish never makes it worse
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
    result = solve(inst, iterations=100)
    assert result.method == "sweep-1pass+polish"
    first_pass = solve_sweep(inst, rotations=1, passes=1)
    assert result.solution.makespan() <= first_pass.makespan()
    result.solution.validate()


def test_same_seed_and_iterations_same_routes():
    inst = generate(70, 3, seed=5, depot="uniform")
    a, b = (solve(inst, seed=7, iterations=150).solution for _ in range(2))
    assert _routes(a) == _routes(b)
    c = solve(inst, seed=8, iterations=150).solution
    assert c.makespan() <= solve(inst, "halo", seed=8).solution.makespan()


def test_a_budget_too_small_for_the_decode_starts_from_the_sweeps_first_pass():
    inst = generate(100, 5, seed=6)
    assert solve(inst, time_limit=0.5).method == solve(inst, "halo").method + "+polish"
    result = solve(inst, time_limit=1e-6)
    assert result.method == "sweep-1pass"  # and no time was left to polish
    result.solution.validate()


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"time_limit": 0}, "time limit must be above 0"),
        ({"time_limit": -1}, "time limit must be above 0"),
        ({"time_limit": float("inf")}, "time limit must be a finite number"),
        ({"iterations": -1}, "iterations must be at least 0"),
        ({"turns": 0}, "turns must be at least 1"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"threads": True}, "threads must be an integer"),
        ({"model": ""}, "model must be a name"),
        ({"budget": 3}, "unknown solve options"),
    ],
)
def test_bad_options_are_one_error(fields, message):
    with pytest.raises(HaloError, match=message):
        solve(generate(10, 2, seed=0), **fields)


def test_options_from_toml_by_the_fields_names(tmp_path):
    path = tmp_path / "opts.toml"
    path.write_text("iterations = 40\nseed = 3\nturns = 2\n")
    options = SolveOptions.from_toml(path)
    assert options == SolveOptions(iterations=40, seed=3, turns=2)
    inst = generate(30, 3, seed=2)
    assert _routes(solve(inst, options=options).solution) == _routes(
        solve(inst, iterations=40, seed=3, turns=2).solution
    )
    path.write_text("iteration = 40\n")
    with pytest.raises(HaloError, match="unknown solve options"):
        SolveOptions.from_toml(path)
    path.write_text("turns = 0\n")
    with pytest.raises(HaloError, match="opts.toml: turns must be at least 1"):
        SolveOptions.from_toml(path)
    path.write_text("turns = \n")
    with pytest.raises(HaloError, match="not TOML"):
        SolveOptions.from_toml(path)


def test_the_result_records_how_the_solution_was_made():
    inst = generate(20, 2, seed=1)
    result = solve(inst, "sweep", seed=4)
    assert result.method == "sweep" and result.runtime_s > 0 and result.options.seed == 4
    data = json.loads(json.dumps(result.to_dict()))
    assert list(data) == ["instance", "method", "num_robots", "makespan", "lower_bound",
                          "routes", "route_lengths", "runtime_s", "seed"]  # fmt: skip
    assert data["makespan"] == result.solution.makespan() and data["seed"] == 4


def test_every_method_is_named_once_with_its_record():
    assert list(METHODS) == ["anytime", "halo", "sweep", "ortools", "lkh"]
    assert [m for m, r in METHODS.items() if r.budgeted] == ["anytime", "ortools", "lkh"]
    assert [m for m, r in METHODS.items() if r.asymmetric] == ["ortools"]


def test_a_clock_method_refuses_a_budget_of_steps():
    with pytest.raises(HaloError, match="ortools has no step count"):
        solve(generate(10, 2, seed=0), "ortools", iterations=5)


def test_a_budget_is_a_deadline_or_steps():
    assert Budget.steps(3).left() is None and not Budget.steps(3).timed
    assert 0 < Budget.seconds(10).left() <= 10
    with pytest.raises(HaloError, match="or both"):
        Budget()
    with pytest.raises(HaloError, match="positive"):
        Budget.seconds(0)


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
    solution = solve(inst, "halo").solution
    assert solution.makespan() == pytest.approx(optimum)
    fast = int(np.argmax(speeds))
    assert len(solution.routes[fast]) == 3
