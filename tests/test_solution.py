import numpy as np
import pytest

from halo_vrp import HaloError, Instance, Solution
from halo_vrp.instance import route_length


def _square() -> Instance:
    return Instance([[1, 0], [1, 1], [0, 1], [-1, 0]], [[0, 0]], 2)


def test_route_lengths_and_makespan():
    sol = Solution(_square(), [[0, 1, 2], [3]])
    np.testing.assert_allclose(sol.route_lengths(), [4.0, 2.0])
    assert sol.makespan() == pytest.approx(4.0)
    assert sol.lower_bound() == pytest.approx(2 * np.sqrt(2))
    sol.validate()


def test_empty_route_has_length_zero():
    assert route_length(np.zeros(2), np.zeros(2), np.zeros((0, 2))) == 0.0
    sol = Solution(_square(), [[0, 1, 2, 3], []])
    assert sol.route_lengths()[1] == 0.0


def test_open_route_ends_at_depot():
    inst = Instance([[1, 0]], [[0, 0]], 1, starts=[[2, 0]])
    assert Solution(inst, [[0]]).makespan() == pytest.approx(2.0)


@pytest.mark.parametrize(
    "routes, message",
    [
        ([[0, 1, 2], []], "task 3 is in no route"),
        ([[0, 1, 2, 3], [3]], "task 3 is in 2 routes"),
        ([[0, 1, 2, 3]], "1 routes for 2 robots"),
        ([[0, 1, 2, 3], [9]], "outside"),
    ],
)
def test_validate_rejects_bad_routes(routes, message):
    with pytest.raises(HaloError, match=message):
        Solution(_square(), routes).validate()


def test_to_dict_uses_file_node_ids():
    inst = Instance([[1, 0], [0, 1]], [[0, 0]], 1, task_ids=[7, 3], depot_ids=[5])
    d = Solution(inst, [[1, 0]]).to_dict()
    assert d["routes"] == [[3, 7]]
    assert d["makespan"] == pytest.approx(2 + np.sqrt(2))
    assert set(d) == {
        "instance",
        "num_robots",
        "makespan",
        "lower_bound",
        "routes",
        "route_lengths",
    }
