import numpy as np
import pytest

from halo_vrp import HaloError, Instance, generate


def test_robot_depots_cycle_over_depots():
    inst = Instance(np.zeros((3, 2)), [[0, 0], [1, 1]], 5)
    np.testing.assert_array_equal(inst.robot_depots[:, 0], [0, 1, 0, 1, 0])
    np.testing.assert_array_equal(inst.robot_starts, inst.robot_depots)


@pytest.mark.parametrize(
    "tasks, depots, m, message",
    [
        ([[0, np.nan]], [[0, 0]], 2, "non-finite"),
        ([[0, 0]], [[np.inf, 0]], 2, "non-finite"),
        ([[0, 0]], [[0, 0]], 0, "at least 1"),
        ([[0, 0]], [[0, 0]], 1.5, "integer"),
        ([[0, 0]], np.zeros((0, 2)), 1, "empty"),
        ([0, 0], [[0, 0]], 1, "shape"),
    ],
)
def test_bad_instances_raise(tasks, depots, m, message):
    with pytest.raises(HaloError, match=message):
        Instance(tasks, depots, m)


def test_lower_bound_single_depot_is_twice_max_radius():
    inst = generate(50, 3, seed=1)
    radius = np.linalg.norm(inst.tasks - inst.depots[0], axis=1).max()
    assert inst.lower_bound() == pytest.approx(2 * radius)


def test_lower_bound_uses_nearest_robot_start_and_depot():
    inst = Instance([[1, 0]], [[0, 0], [3, 0]], 2, starts=[[0, 0], [1, 1]])
    # robot 0: 1 + 1; robot 1: from (1,1) to (1,0) is 1, then back to (3,0) is 2
    assert inst.lower_bound() == pytest.approx(2.0)


def test_generators_are_seeded():
    for depot in ("centre", "uniform", "per-robot"):
        for dist in ("uniform", "clustered"):
            a = generate(30, 4, seed=7, depot=depot, distribution=dist)
            b = generate(30, 4, seed=7, depot=depot, distribution=dist)
            c = generate(30, 4, seed=8, depot=depot, distribution=dist)
            np.testing.assert_array_equal(a.tasks, b.tasks)
            np.testing.assert_array_equal(a.depots, b.depots)
            assert not np.array_equal(a.tasks, c.tasks)
            assert a.tasks.min() >= 0 and a.tasks.max() <= 1
    assert len(generate(5, 4, depot="per-robot").depots) == 4
    with pytest.raises(HaloError, match="depot mode"):
        generate(5, 2, depot="moon")


def test_with_robots_keeps_nodes():
    inst = generate(10, 2, seed=0)
    other = inst.with_robots(7)
    assert other.num_robots == 7
    np.testing.assert_array_equal(other.tasks, inst.tasks)
    np.testing.assert_array_equal(other.task_ids, inst.task_ids)
