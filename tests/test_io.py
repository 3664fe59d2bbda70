import json

import numpy as np
import pytest
import vrplib

from halo_vrp import HaloError, Instance, Solution, generate, io, solve
from halo_vrp.options import SolveOptions
from halo_vrp.solve import Result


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
    sol = Solution(inst, [[0, 2], [1, 3], [4], [5]])
    io.write_json(tmp_path / "s.json", Result(sol, "hand", 0.5, SolveOptions(seed=3)))
    data = json.loads((tmp_path / "s.json").read_text())
    assert (data["method"], data["runtime_s"], data["seed"]) == ("hand", 0.5, 3)
    assert data["routes"] == [[2, 5], [4, 6], [7], [8]]
    assert data["makespan"] == pytest.approx(sol.makespan())
    io.write_sol(tmp_path / "s.sol", sol)
    back = vrplib.read_solution(tmp_path / "s.sol")
    assert [list(r) for r in back["routes"]] == data["routes"]
    assert back["cost"] == pytest.approx(sol.makespan(), abs=1e-5)


def _vrp(tmp_path, body: str, name: str = "x.vrp"):
    """A VRPLIB file of ``body`` (its header and sections), and its path."""
    path = tmp_path / name
    path.write_text(body.strip() + "\nEOF\n")
    return path


# depot 1; tasks 2, 3, 4 (symmetric costs of the hand-computed example in test_baselines)
LOWER_ROW = """
NAME: hand
TYPE: MTSP
DIMENSION: 4
VEHICLES: 2
EDGE_WEIGHT_TYPE: EXPLICIT
EDGE_WEIGHT_FORMAT: LOWER_ROW
EDGE_WEIGHT_SECTION
2
4 3
4 5 2
"""
HAND = np.array([[0, 2, 4, 4], [2, 0, 3, 5], [4, 3, 0, 2], [4, 5, 2, 0]], float)


def test_explicit_matrix_without_coordinates_is_honoured_and_embedded(tmp_path):
    inst = io.read(_vrp(tmp_path, LOWER_ROW))[0]
    np.testing.assert_array_equal(inst.costs, HAND)
    assert inst.embedded and not inst.euclidean and inst.symmetric
    sol = Solution(inst, [[0], [1, 2]])
    np.testing.assert_allclose(sol.route_lengths(), [4.0, 10.0])


def test_explicit_matrix_keeps_file_coordinates_for_positions(tmp_path):
    body = LOWER_ROW + "NODE_COORD_SECTION\n1 0 0\n2 2 0\n3 4 1\n4 4 -1\n"
    inst = io.read(_vrp(tmp_path, body))[0]
    assert not inst.embedded
    np.testing.assert_array_equal(inst.tasks, [[2, 0], [4, 1], [4, -1]])
    # the costs stay the file's, not the coordinates' distances
    assert Solution(inst, [[0], [1, 2]]).makespan() == 10.0


def test_depot_in_the_middle_reorders_the_matrix(tmp_path):
    body = LOWER_ROW + "DEPOT_SECTION\n3\n-1\n"
    inst = io.read(_vrp(tmp_path, body))[0]
    np.testing.assert_array_equal(inst.depot_ids, [3])
    np.testing.assert_array_equal(inst.task_ids, [1, 2, 4])
    order = [2, 0, 1, 3]
    np.testing.assert_array_equal(inst.costs, HAND[np.ix_(order, order)])


def test_service_times_are_read_and_counted(tmp_path):
    body = LOWER_ROW + "SERVICE_TIME_SECTION\n1 0\n2 1\n3 0.5\n4 0.5\n"
    inst = io.read(_vrp(tmp_path, body))[0]
    np.testing.assert_array_equal(inst.service, [1, 0.5, 0.5])
    np.testing.assert_allclose(Solution(inst, [[0], [1, 2]]).route_lengths(), [5.0, 11.0])
    one = io.read(_vrp(tmp_path, LOWER_ROW.replace("VEHICLES: 2", "VEHICLES: 2\nSERVICE_TIME: 3")))
    np.testing.assert_array_equal(one[0].service, [3, 3, 3])


def test_depot_service_time_is_refused(tmp_path):
    body = LOWER_ROW + "SERVICE_TIME_SECTION\n1 2\n2 1\n3 0.5\n4 0.5\n"
    with pytest.raises(HaloError, match="depot 1 a service time"):
        io.read(_vrp(tmp_path, body))


def test_euc_2d_float_by_default_and_tsplib_rounding_on_request(data_dir):
    plain = io.read(data_dir / "two_depots.vrp")[0]
    assert plain.euclidean
    rounded = io.read(data_dir / "two_depots.vrp", tsplib_rounding=True)[0]
    np.testing.assert_array_equal(rounded.costs, np.floor(plain.travel_matrix() + 0.5))


@pytest.mark.parametrize(
    "kind, check",
    [
        ("CEIL_2D", np.ceil),
        ("FLOOR_2D", np.floor),
        ("ATT", None),
        ("GEO", None),
        ("MAN_2D", None),
        ("MAX_2D", None),
        ("EXACT_2D", None),
    ],
)
def test_coordinate_weight_types_become_their_matrices(data_dir, tmp_path, kind, check):
    text = (data_dir / "two_depots.vrp").read_text().replace("EUC_2D", kind)
    inst = io.read(_vrp(tmp_path, text))[0]
    assert not inst.euclidean and not inst.embedded
    if check is not None:
        pts = np.concatenate([inst.depots, inst.tasks])
        np.testing.assert_array_equal(
            inst.costs, check(np.linalg.norm(pts[:, None] - pts[None], axis=-1))
        )


@pytest.mark.parametrize(
    "extra, message",
    [
        ("TIME_WINDOW_SECTION\n1 0 9\n2 0 9\n3 0 9\n4 0 9\n", "TIME_WINDOW_SECTION is not"),
        ("FIXED_EDGES_SECTION\n1 2\n-1\n", "FIXED_EDGES_SECTION is not"),
        ("DEMAND_SECTION\n1 0\n2 1\n3 1\n4 1\n", "DEMAND_SECTION with demands"),
    ],
)
def test_sections_that_change_the_problem_are_refused(tmp_path, extra, message):
    with pytest.raises(HaloError, match=message):
        io.read(_vrp(tmp_path, LOWER_ROW + extra))


def test_zero_demands_and_route_limits(tmp_path):
    zero = LOWER_ROW + "DEMAND_SECTION\n1 0\n2 0\n3 0\n4 0\n"
    assert io.read(_vrp(tmp_path, zero))[0].num_tasks == 3
    limit = LOWER_ROW.replace("VEHICLES: 2", "VEHICLES: 2\nDISTANCE: 10")
    with pytest.raises(HaloError, match="DISTANCE limits"):
        io.read(_vrp(tmp_path, limit))


@pytest.mark.parametrize("kind", ["EUC_3D", "XRAY1", "SPECIAL", "FOO"])
def test_unsupported_weight_types_are_refused(data_dir, tmp_path, kind):
    text = (data_dir / "two_depots.vrp").read_text().replace("EUC_2D", kind)
    with pytest.raises(HaloError, match="EDGE_WEIGHT_TYPE"):
        io.read(_vrp(tmp_path, text))


@pytest.mark.parametrize(
    "body, message",
    [
        (LOWER_ROW.replace("4 5 2", "4 5"), "holds 5 values; LOWER_ROW of 4 nodes needs 6"),
        (LOWER_ROW.replace("4 5 2", "4 nan 2"), "non-finite entry from node 2 to node 4"),
        (LOWER_ROW.replace("4 5 2", "4 -5 2"), "negative entry from node 2 to node 4"),
        (LOWER_ROW.replace("LOWER_ROW", "LOWER_DIAG_ROW").replace("2\n4 3", "0\n2 1\n4 3 0")
         .replace("4 5 2", "4 5 2 0"), "non-zero diagonal entry from node 2 to node 2"),
        (LOWER_ROW.replace("4 5 2", "4 x 2"), "non-numeric"),
        (LOWER_ROW.replace("EXPLICIT", "EUC_2D"), "needs EDGE_WEIGHT_TYPE EXPLICIT"),
        (LOWER_ROW.replace("EDGE_WEIGHT_SECTION\n2\n4 3\n4 5 2", ""), "needs an EDGE_WEIGHT"),
    ],
)  # fmt: skip
def test_bad_matrices_are_one_clear_error(tmp_path, body, message):
    with pytest.raises(HaloError, match=message):
        io.read(_vrp(tmp_path, body))


def test_explicit_round_trip_keeps_costs_exactly(tmp_path):
    inst = generate(15, 3, seed=4, depot="uniform")
    io.write_vrplib(tmp_path / "e.vrp", inst, explicit=True)
    back = io.read(tmp_path / "e.vrp")[0]
    np.testing.assert_array_equal(back.costs, inst.travel_matrix())
    np.testing.assert_array_equal(back.tasks, inst.tasks)
    timed = Instance(
        inst.tasks, inst.depots, 3, costs=back.costs, service=np.arange(15) / 7, embedded=False
    )
    io.write_vrplib(tmp_path / "s.vrp", timed)
    np.testing.assert_array_equal(io.read(tmp_path / "s.vrp")[0].service, timed.service)
    with pytest.raises(HaloError, match="speeds"):
        io.write_vrplib(tmp_path / "v.vrp", Instance(inst.tasks, inst.depots, 1, speeds=[2.0]))


def test_npz_instance_with_a_matrix(tmp_path):
    path = tmp_path / "m.npz"
    np.savez(path, dist=HAND, service=[0, 1, 0.5, 0.5], speeds=[1.0, 2.0])
    inst = io.read(path)[0]
    assert inst.num_robots == 2 and inst.embedded
    np.testing.assert_array_equal(inst.costs, HAND)
    np.testing.assert_array_equal(inst.task_ids, [1, 2, 3])
    np.testing.assert_allclose(Solution(inst, [[0], [1, 2]]).route_lengths(), [5.0, 6.0])
    io.write_npz(tmp_path / "back.npz", [inst])
    again = io.read(tmp_path / "back.npz")[0]
    np.testing.assert_array_equal(again.costs, inst.costs)
    np.testing.assert_array_equal(again.speeds, inst.speeds)


@pytest.mark.parametrize(
    "arrays, message",
    [
        ({"dist": np.ones((3, 4))}, "square matrix"),
        ({"dist": HAND[:3, :3] * np.nan}, "non-finite"),
        ({"dist": HAND, "depots": [7]}, "'depots' must list"),
        ({"dist": HAND, "locs": np.zeros((3, 2))}, "'locs' must have shape"),
        ({"dist": HAND, "speeds": [1.0, -1.0]}, "speeds must be finite and positive"),
    ],
)
def test_bad_npz_instances(tmp_path, arrays, message):
    path = tmp_path / "m.npz"
    np.savez(path, vehicles=2, **arrays)
    with pytest.raises(HaloError, match=message):
        io.read(path)


@pytest.mark.parametrize("method", ["sweep", "halo"])
def test_explicit_form_gives_the_same_answer_as_coordinates(tmp_path, method):
    # integer coordinates, as in TSPLIB: the matrix holds bit for bit the distances the
    # coordinate path computes, so every decision is the same
    unit = generate(60, 4, seed=5, depot="uniform")
    inst = Instance(np.round(unit.tasks * 1000), np.round(unit.depots * 1000), 4, name="i")
    io.write_vrplib(tmp_path / "i.vrp", inst, explicit=True)
    explicit = io.read(tmp_path / "i.vrp")[0]
    a, b = (solve(i, method, seed=1).solution for i in (inst, explicit))
    assert [r.tolist() for r in a.routes] == [r.tolist() for r in b.routes]
    assert a.makespan() == b.makespan()


ROWS_OUT_OF_ORDER = """NAME: ids
TYPE: MTSP
DIMENSION: 3
EDGE_WEIGHT_TYPE: EUC_2D
NODE_COORD_SECTION
1 0 0
3 10 0
2 1 0
SERVICE_TIME_SECTION
1 0
2 5
3 0
"""


def test_node_ids_are_taken_from_the_rows_not_their_order(tmp_path):
    # node 1 the depot at 0, node 2 at 1 with service 5, node 3 at 10: with two robots one
    # goes to node 3 and back (20), the other serves node 2 (1 + 5 + 1 = 7); optimum 20
    path = tmp_path / "ids.vrp"
    path.write_text(ROWS_OUT_OF_ORDER)
    inst = io.read(path, 2)[0]
    np.testing.assert_array_equal(inst.task_ids, [2, 3])
    np.testing.assert_array_equal(inst.tasks, [[1, 0], [10, 0]])
    np.testing.assert_array_equal(inst.service, [5, 0])
    assert solve(inst, iterations=20).solution.makespan() == pytest.approx(20.0)
    assert solve(inst, "ortools", time_limit=0.5).solution.makespan() == pytest.approx(20.0)


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("3 10 0\n", "2 10 0\n", "NODE_COORD_SECTION lists node 2 twice"),
        ("3 10 0\n", "4 10 0\n", "NODE_COORD_SECTION lists node 4, outside 1..3"),
        ("3 10 0\n", "0 10 0\n", "NODE_COORD_SECTION lists node 0, outside 1..3"),
        ("3 10 0\n", "x3 10 0\n", "not an integer"),
        ("2 5\n3 0\n", "2 5\n2 0\n", "SERVICE_TIME_SECTION lists node 2 twice"),
        ("2 5\n3 0\n", "3 5\n4 0\n", "SERVICE_TIME_SECTION lists node 4, outside 1..3"),
    ],
)
def test_repeated_or_unknown_node_ids_are_one_error(tmp_path, old, new, message):
    path = tmp_path / "ids.vrp"
    path.write_text(ROWS_OUT_OF_ORDER.replace(old, new))
    with pytest.raises(HaloError, match=message):
        io.read(path, 2)
