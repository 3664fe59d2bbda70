import math
from dataclasses import replace

import numpy as np
import pytest

from halo_vrp.online import SimConfig, simulate
from halo_vrp.online.contract import RobotView

SMALL = dict(num_robots=4, num_tasks=30)


def _central_greedy(starts, ends, tasks):
    """Naive central sequential greedy: the (robot, task, place) giving the shortest path."""
    paths = [[] for _ in starts]
    left = set(range(len(tasks)))

    def length(i, path):
        pts = [starts[i], *tasks[path], ends[i]]
        return sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False))

    while left:
        best = None
        for i in range(len(starts)):
            for j in sorted(left):
                for pos in range(len(paths[i]) + 1):
                    cand = paths[i][:pos] + [j] + paths[i][pos:]
                    key = (round(length(i, cand), 9), i, j)
                    if best is None or key < best[0]:
                        best = (key, i, cand)
        _, i, cand = best
        paths[i] = cand
        left -= set(cand)
    return paths


def test_cbba_fully_connected_is_central_greedy():
    from halo_vrp.online import auction

    rng = np.random.default_rng(0)
    for trial in range(5):
        r, k = 1 + trial % 4, 6 + 2 * trial
        starts, ends, tasks = rng.random((r, 2)), rng.random((r, 2)), rng.random((k, 2))
        got = auction(starts, ends, tasks, np.ones((r, r), dtype=bool))
        assert got == _central_greedy(starts, ends, tasks)


def test_cbba_disconnected_robots_plan_alone():
    from halo_vrp.online import auction

    rng = np.random.default_rng(1)
    starts, tasks = rng.random((3, 2)), rng.random((8, 2))
    got = auction(starts, starts, tasks, np.zeros((3, 3), dtype=bool))
    # unlinked robots each take what they bid best on; no task is lost or doubled
    assert sorted(sum(got, [])) == list(range(8))


def test_cbba_past_awards_stand_unless_it_has_nothing():
    from halo_vrp.online.policies.cbba import CBBA

    tasks = np.array([[0.1, 0.5], [0.9, 0.5], [0.8, 0.6]])
    view = RobotView(
        time=1.0,
        robot=0,
        position=np.array([0.5, 0.5]),
        depot=np.array([0.5, 0.5]),
        task_ids=np.array([3, 4, 5]),
        task_positions=tasks,
        claims=np.array([7, 0, -1]),  # task 3 last claimed by robot 7, out of radio range
    )
    assert sorted(CBBA().plan(view).tolist()) == [4, 5]
    assert sorted(CBBA(sticky=False).plan(view).tolist()) == [3, 4, 5]
    # everything it knows is held by others: it takes it all rather than idle
    held = replace(view, claims=np.array([7, 7, 8]))
    assert sorted(CBBA().plan(held).tolist()) == [3, 4, 5]


def test_cbba_heads_on_to_the_task_it_was_heading_to():
    from halo_vrp.online.policies.cbba import CBBA

    # alone at (0.5, 0.5), home at (0.1, 0.5): the bundle visits the nearer task 4 first,
    # unless the robot was heading to 5
    view = RobotView(
        time=1.0,
        robot=0,
        position=np.array([0.5, 0.5]),
        depot=np.array([0.1, 0.5]),
        task_ids=np.array([4, 5]),
        task_positions=np.array([[0.55, 0.5], [0.2, 0.5]]),
    )
    assert CBBA().plan(view).tolist() == [4, 5]
    assert CBBA().plan(replace(view, plan=np.array([5, 4]))).tolist() == [5, 4]
    assert CBBA().plan(replace(view, plan=np.array([9]))).tolist() == [4, 5]  # 9 is done


@pytest.mark.slow  # a whole mission
def test_cbba_at_the_edge_of_radio_range_completes():
    # robots' bundles alternated step by step here, and one swung between two plans until the
    # time limit
    cfg = SimConfig(10, 100, hidden=0.0, comm_radius=0.3, obs_radius=0.3, seed=6)
    assert simulate(cfg, "cbba").tasks_completed == 100


def test_cbba_runs_in_the_simulator():
    r = simulate(SimConfig(6, 30, hidden=0.5, comm_radius=0.3, message_loss=0.3, seed=1), "cbba")
    assert r.complete and r.tasks_completed == 30
