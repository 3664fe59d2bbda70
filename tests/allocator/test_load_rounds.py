import numpy as np
import pytest


def test_hull_area_and_perimeter():
    from halo_vrp.allocator.load_rounds import hull_area_perimeter

    # the unit square's corners, a point inside, one on an edge, a corner twice; equal x values
    xs = np.array([0.0, 1, 1, 0, 0.5, 1, 0])
    ys = np.array([0.0, 0, 1, 1, 0.5, 0.3, 0])
    assert hull_area_perimeter(xs, ys) == pytest.approx((1.0, 4.0))
    # collinear: no area, there and back
    assert hull_area_perimeter(np.array([0.0, 2, 5]), np.array([1.0, 1, 1])) == pytest.approx(
        (0.0, 10.0)
    )
    assert hull_area_perimeter(np.array([3.0]), np.array([4.0])) == (0.0, 0.0)


def test_hull_load_by_hand():
    from halo_vrp.allocator.load_rounds import HULL_BHH, hull_load

    tasks = np.array([[1.0, 0], [1, 1], [0, 1], [3, 0], [9, 9]])
    robots = np.array([[0.0, 0], [2, 0]])
    depots = np.array([[0.0, 0], [4, 0]])
    assign = np.array([0, 0, 0, 1, 1])
    seen = np.array([True, True, True, True, False])  # task 4 is nobody's to count
    load = np.empty(2)
    hull_load(assign, tasks, robots, depots, seen, load)
    # robot 0: the unit square (area 1, perimeter 4) with 3 tasks; robot 1: from (2, 0) through
    # (3, 0) to its depot at (4, 0), a segment whose hull perimeter is 2 there and 2 back (the
    # estimate is of a closed route; offline, where robots start at their depots, it is one)
    assert load.tolist() == pytest.approx([np.sqrt(4**2 + HULL_BHH**2 * 3 * 1), 4.0])
