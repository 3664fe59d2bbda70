import json
import math

import numpy as np
import pytest

from halo_vrp.errors import HaloError
from halo_vrp.online import Greedy, OwnRoute, SimConfig, get_policy, simulate
from halo_vrp.online.knowledge import CoverageGrid
from halo_vrp.online.policies import RobotView, nearest_chain

SMALL = dict(num_robots=4, num_tasks=30)


def test_same_seed_same_result():
    cfg = SimConfig(**SMALL, hidden=0.5, message_loss=0.3, seed=5)
    a, b = simulate(cfg, OwnRoute()), simulate(cfg, OwnRoute())
    da, db = a.to_dict(), b.to_dict()
    for d in (da, db):
        d.pop("replan_ms_mean"), d.pop("replan_ms_p95")
    assert da == db
    assert simulate(SimConfig(**SMALL, seed=6), OwnRoute()).makespan != a.makespan


@pytest.mark.parametrize("policy", ["own-route", "greedy"])
@pytest.mark.parametrize("hidden", [0.0, 0.5])
def test_every_task_completed(policy, hidden):
    for seed in range(2):
        r = simulate(SimConfig(**SMALL, hidden=hidden, seed=seed), policy)
        assert r.complete and r.status == r.status_local == "ok"
        assert r.tasks_completed == r.tasks_total == SMALL["num_tasks"]
        assert r.makespan >= r.completion_time > 0
        assert r.makespan_local >= r.completion_time_local > 0
        assert r.replans > 0 and r.replan_ms_p95 >= 0


def test_faults_lose_no_task():
    for seed in range(3):
        cfg = SimConfig(10, 40, hidden=0.5, message_loss=0.3, crash_fraction=0.2, seed=seed)
        r = simulate(cfg, OwnRoute())
        assert r.complete and r.tasks_completed == 40
        assert r.messages_delivered < r.messages or r.messages == 0


def _check_trace(result, cfg, tmp_path):
    path = tmp_path / "trace.json"
    result.write_trace(path)
    tr = json.loads(path.read_text())
    tasks = np.array(tr["tasks"])
    done = [c[0] for c in tr["completions"]]
    assert sorted(done) == list(range(cfg.num_tasks))
    for task, robot, t, x, y in tr["completions"]:
        assert np.allclose([x, y], tasks[task])
        # the robot's track passes through the task at time t
        w = np.array(tr["waypoints"][robot])
        assert w[0, 0] <= t <= w[-1, 0] + 1e-9
        k = np.searchsorted(w[:, 0], t)
        k = min(max(k, 1), len(w) - 1)
        a, b = w[k - 1], w[k]
        s = 0.0 if b[0] - a[0] < 1e-15 else (t - a[0]) / (b[0] - a[0])
        assert np.allclose(a[1:] + s * (b[1:] - a[1:]), [x, y], atol=1e-7)
    times = [c[2] for c in tr["completions"]]
    assert times == sorted(times)
    for i, w in enumerate(tr["waypoints"]):
        w = np.array(w)
        assert np.allclose(w[0, 1:], tr["depots"][i])
        step = np.hypot(*np.diff(w[:, 1:], axis=0).T)
        assert (step <= np.diff(w[:, 0]) + 1e-9).all()
    return tr


@pytest.mark.parametrize("beacon", [True, False])
def test_trace_consistent_with_unit_speed(tmp_path, beacon):
    cfg = SimConfig(**SMALL, hidden=0.5, crash_fraction=0.25, beacon=beacon, seed=2)
    r = simulate(cfg, Greedy(), trace=True)
    tr = _check_trace(r, cfg, tmp_path)
    ends = [w[-1] for w in tr["waypoints"]]
    assert max(e[0] for e in ends) <= (r.makespan if beacon else r.makespan_local) + 1e-9
    dist = [
        sum(math.dist(a[1:], b[1:]) for a, b in zip(w, w[1:], strict=False))
        for w in tr["waypoints"]
    ]
    assert np.allclose(dist, r.distance)


def test_beacon_world_homes_every_survivor(tmp_path):
    cfg = SimConfig(**SMALL, seed=3)
    r = simulate(cfg, OwnRoute(), trace=True)
    for w, depot in zip(r.trace.waypoints, r.trace.depots, strict=True):
        assert np.allclose(w[-1][1:], depot)
    assert math.isclose(max(w[-1][0] for w in r.trace.waypoints), r.makespan)


def test_local_rule_can_be_fooled_but_never_hangs():
    # one robot, huge hidden share, tiny radius: it may well sweep and go home early; the run
    # must end with a status either way
    cfg = SimConfig(1, 5, hidden=0.8, obs_radius=0.05, max_time=30.0, seed=0)
    r = simulate(cfg, OwnRoute())
    assert r.status_local in ("ok", "incomplete", "max_time")
    assert r.status == "ok" and r.tasks_completed == 5


def test_max_time_flags():
    r = simulate(SimConfig(2, 50, max_time=0.2, seed=0), OwnRoute())
    assert r.status == r.status_local == "max_time" and not r.complete
    assert r.tasks_completed < 50 and r.to_dict()["makespan"] is None


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(num_robots=0, num_tasks=5),
        dict(num_robots=2, num_tasks=0),
        dict(num_robots=2, num_tasks=5, hidden=1.0),
        dict(num_robots=2, num_tasks=5, hidden=-0.1),
        dict(num_robots=2, num_tasks=5, comm_radius=-1),
        dict(num_robots=2, num_tasks=5, obs_radius=0),
        dict(num_robots=2, num_tasks=5, dt=0),
        dict(num_robots=2, num_tasks=5, message_loss=1.0),
        dict(num_robots=2, num_tasks=5, crash_fraction=1.0),
        dict(num_robots=2, num_tasks=5, crash_fraction=0.8),
        dict(num_robots=2, num_tasks=5, crash_time=-1.0),
        dict(num_robots=2, num_tasks=5, max_time=0.001),
    ],
)
def test_invalid_config(kwargs):
    with pytest.raises(HaloError):
        SimConfig(**kwargs)


def test_unknown_policy():
    with pytest.raises(HaloError):
        get_policy("nope")


def test_policies_plan_known_tasks():
    view = RobotView(
        time=0.0,
        robot=0,
        position=np.array([0.0, 0.0]),
        depot=np.array([0.0, 0.0]),
        task_ids=np.array([3, 7, 9]),
        task_positions=np.array([[0.9, 0.0], [0.1, 0.0], [0.5, 0.0]]),
    )
    assert Greedy().plan(view).tolist() == [7, 9, 3]
    assert sorted(OwnRoute().plan(view).tolist()) == [3, 7, 9]
    assert nearest_chain(np.zeros(2), np.zeros((0, 2))).tolist() == []


def test_coverage_cells_wholly_in_view():
    grid = CoverageGrid(0.3)
    assert grid.cell <= 0.15
    seen = grid.in_view(np.array([[0.5, 0.5]]))[0]
    corners = np.abs(grid.centres - 0.5) + grid.cell / 2
    assert (np.hypot(*corners[seen].T) <= 0.3 + 1e-12).all() and seen.any()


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


def test_cbba_runs_in_the_simulator():
    r = simulate(SimConfig(6, 30, hidden=0.5, comm_radius=0.3, message_loss=0.3, seed=1), "cbba")
    assert r.complete and r.tasks_completed == 30
