import json

import numpy as np
import pytest
import vrplib

from halo_vrp import HaloError, Solution, generate, io


def test_vrplib_round_trip_multi_depot(tmp_path):
    inst = generate(12, 5, seed=3, depot="per-robot")
    path = tmp_path / "x.vrp"
    io.write_vrplib(path, inst)
    back = io.read(path)[0]
    assert back.num_robots == 5
    np.testing.assert_array_equal(back.depots, inst.depots)
    np.testing.assert_array_equal(back.tasks, inst.tasks)
    np.testing.assert_array_equal(back.task_ids, inst.task_ids)


def test_read_two_depots(data_dir):
    inst = io.read(data_dir / "two_depots.vrp")[0]
    assert inst.num_robots == 4
    np.testing.assert_array_equal(inst.depot_ids, [1, 3])
    np.testing.assert_array_equal(inst.task_ids, [2, 4, 5, 6, 7, 8])
    np.testing.assert_array_equal(inst.robot_depots, [[0, 0], [10, 10], [0, 0], [10, 10]])
    assert io.read(data_dir / "two_depots.vrp", num_robots=2)[0].num_robots == 2


def test_tsp_without_depot_section_uses_first_node(data_dir):
    inst = io.read(data_dir / "square.tsp", 2)[0]
    np.testing.assert_array_equal(inst.depots, [[0, 0]])
    assert inst.num_tasks == 4


def test_tsp_without_fleet_size_asks_for_it(data_dir):
    with pytest.raises(HaloError, match="--robots"):
        io.read(data_dir / "square.tsp")


@pytest.mark.parametrize(
    "name, message",
    [
        ("nan_coord.tsp", "non-finite"),
        ("bad_depot.vrp", "unknown depot id"),
        ("malformed.tsp", "non-numeric"),
        ("missing.vrp", "no such file"),
    ],
)
def test_bad_files_raise_one_clear_error(data_dir, name, message):
    with pytest.raises(HaloError, match=message):
        io.read(data_dir / name, 2)


def test_unknown_suffix(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("hello")
    with pytest.raises(HaloError, match="unknown instance format"):
        io.read(path, 2)


def test_npz_round_trip(tmp_path):
    insts = [generate(9, 3, seed=s, depot="uniform") for s in range(4)]
    path = tmp_path / "b.npz"
    io.write_npz(path, insts)
    back = io.read(path, 3)
    assert len(back) == 4
    for a, b in zip(insts, back, strict=True):
        np.testing.assert_array_equal(a.tasks, b.tasks)
        np.testing.assert_array_equal(a.depots, b.depots)
        np.testing.assert_array_equal(b.task_ids, np.arange(1, 10))


def test_npz_needs_locs(tmp_path):
    path = tmp_path / "b.npz"
    np.savez(path, other=np.zeros(3))
    with pytest.raises(HaloError, match="locs"):
        io.read(path, 2)
    path.write_bytes(b"not a zip")
    with pytest.raises(HaloError, match="npz"):
        io.read(path, 2)


def test_json_and_sol(tmp_path, data_dir):
    inst = io.read(data_dir / "two_depots.vrp")[0]
    sol = Solution(inst, [[0, 2], [1, 3], [4], [5]], method="hand")
    io.write_json(tmp_path / "s.json", sol)
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["routes"] == [[2, 5], [4, 6], [7], [8]]
    assert data["makespan"] == pytest.approx(sol.makespan())
    io.write_sol(tmp_path / "s.sol", sol)
    back = vrplib.read_solution(tmp_path / "s.sol")
    assert [list(r) for r in back["routes"]] == data["routes"]
    assert back["cost"] == pytest.approx(sol.makespan(), abs=1e-5)
