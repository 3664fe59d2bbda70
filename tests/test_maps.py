from dataclasses import replace

import matplotlib.pyplot as plt
import networkx as nx
import numpy as np
import pytest

from halo_vrp import HaloError, io, solve
from halo_vrp.maps import grid_map, map_instance, read_grid, read_road, warehouse
from halo_vrp.plotting import plot_solution

# a 3 x 4 room with one shelf cell in the middle of the top row:
# . # . .
# . . . .
# . . . .
ROOM = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], bool)


def test_grid_costs_are_shortest_paths_around_shelves():
    # (0, 0) and (0, 2) sit either side of the shelf; the diagonals past its corners are
    # refused, so the way round is down, right, right, up: 4
    free = {tuple(map(int, rc)): i for i, rc in enumerate(np.argwhere(~ROOM))}
    m = replace(grid_map(ROOM), nodes=np.array([free[(0, 0)], free[(0, 2)], free[(2, 3)]]))
    d = m.costs()
    assert d[0, 1] == d[1, 0] == pytest.approx(4.0)
    assert d[1, 2] == pytest.approx(1 + np.sqrt(2))  # one step down, one diagonal


def test_warehouse_instance_solves_and_its_makespan_is_recomputed(tmp_path):
    base = grid_map(warehouse(bays=3, rows=3, shelf=6), cell=0.5)
    inst, on_map = map_instance(base, 40, 4, seed=1, service=0.25)
    assert inst.symmetric and not inst.embedded
    sol = solve(inst, time_limit=0.2).solution
    sol.validate()
    for i, route in enumerate(sol.routes):
        nodes = np.concatenate([[0], 1 + route, [0]]) if len(route) else []
        travel = sum(inst.costs[a, b] for a, b in zip(nodes[:-1], nodes[1:], strict=True))
        expected = travel + 0.25 * len(route) if len(route) else 0.0
        assert sol.route_lengths()[i] == pytest.approx(expected)
    io.write_npz(tmp_path / "w.npz", [inst], on_map=on_map)
    back = io.read(tmp_path / "w.npz")[0]
    np.testing.assert_array_equal(back.costs, inst.costs)
    again = io.read_map(tmp_path / "w.npz")
    np.testing.assert_array_equal(again.nodes, on_map.nodes)
    assert again.cell == 0.5


def test_plotted_routes_follow_the_maps_shortest_paths():
    base = grid_map(warehouse(bays=2, rows=2, shelf=5))
    inst, on_map = map_instance(base, 12, 2, seed=3)
    sol = solve(inst, "sweep").solution
    ax = plot_solution(sol, on_map=on_map)
    blocked = on_map.blocked
    h = blocked.shape[0]
    drawn = [line.get_xydata() for line in ax.lines]
    assert len(drawn) == sum(len(r) > 0 for r in sol.routes)
    for path, length in zip(
        drawn, sol.route_lengths()[[len(r) > 0 for r in sol.routes]], strict=True
    ):
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert steps.sum() == pytest.approx(length)  # the route's own cost, leg by leg
        assert steps.max() <= np.sqrt(2) + 1e-9  # cell to neighbouring cell
        rows, cols = (h - path[:, 1] - 0.5).astype(int), (path[:, 0] - 0.5).astype(int)
        assert not blocked[rows, cols].any()  # never through a shelf
    plt.close("all")


def test_grid_pictures_and_arrays(tmp_path):
    np.save(tmp_path / "g.npy", ROOM.astype(np.uint8))
    np.testing.assert_array_equal(read_grid(tmp_path / "g.npy"), ROOM)
    plt.imsave(tmp_path / "g.png", ~ROOM, cmap="gray")  # white floor, black shelf
    np.testing.assert_array_equal(read_grid(tmp_path / "g.png"), ROOM)
    (tmp_path / "g.txt").write_text("x")
    with pytest.raises(HaloError, match="a .png or .npy"):
        read_grid(tmp_path / "g.txt")


def test_road_graph_one_way_streets_make_asymmetric_costs(tmp_path):
    g = nx.DiGraph()
    for v, (x, y) in enumerate([(0, 0), (1, 0), (1, 1), (0, 1)]):
        g.add_node(str(v), x=x, y=y)
    for a, b in [(0, 1), (1, 2), (2, 3), (3, 0)]:  # a one-way ring
        g.add_edge(str(a), str(b), length=1.0)
    nx.write_graphml(g, tmp_path / "ring.graphml")
    inst, _ = map_instance(read_road(tmp_path / "ring.graphml"), 3, 1, depot=(0, 0))
    assert not inst.symmetric
    assert inst.costs[0, 1] == 1.0 and inst.costs[1, 0] == 3.0  # around the ring
    assert solve(inst, time_limit=0.5).solution.makespan() == pytest.approx(4.0)  # ortools


def test_a_map_in_pieces_is_refused():
    split = np.zeros((3, 5), bool)
    split[:, 2] = True  # a wall from top to bottom
    with pytest.raises(HaloError, match="places for tasks"):
        map_instance(grid_map(split), 7, 1, depot=(0.5, 0.5))
