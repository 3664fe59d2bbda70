import json
import math

import numpy as np
import pytest

from halo_vrp.baselines import ortools_routes
from halo_vrp.baselines.insertion import complete_routes
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.online import OwnRoute, Scenario, SimConfig, simulate
from halo_vrp.online.oracle import oracle_instance, oracle_result
from halo_vrp.online.policies import central as central_module
from halo_vrp.online.policies.central import OrtoolsRH, PolishRH
from halo_vrp.solution import Solution

# a solution cap reached long before the time limit: runs do not depend on the machine's speed
FIXED_SEARCH = dict(time_limit=30.0, solution_limit=10)


def _comparable(result):
    d = result.to_dict()
    d.pop("replan_ms_mean"), d.pop("replan_ms_p95")
    return d


def test_ortools_rh_completes_every_task():
    policy = OrtoolsRH()
    r = simulate(SimConfig(num_robots=3, num_tasks=15, seed=0), policy)
    assert r.status == r.status_local == "ok" and r.complete
    assert r.tasks_completed == 15
    assert r.makespan >= r.completion_time > 0
    assert r.duplicate_arrivals == 0
    assert policy.fallbacks == 0 and policy.mispredictions == 0
    # one solve per replanning step, shared by the robots replanning in it
    assert 0 < policy.solves < 2 * r.replans


@pytest.mark.parametrize(
    "cfg, warm",
    [
        (SimConfig(3, 15, hidden=0.5, seed=1), False),
        (SimConfig(4, 20, crash_fraction=0.25, message_loss=0.3, seed=2), False),
        (SimConfig(4, 20, hidden=0.5, crash_fraction=0.25, seed=3), True),
    ],
)
def test_ortools_rh_deterministic_under_a_solution_limit(cfg, warm):
    # from a warm start improving solutions come rarely: a smaller cap keeps the test short
    search = {**FIXED_SEARCH, "solution_limit": 3} if warm else FIXED_SEARCH
    a = OrtoolsRH(**search, warm_start=warm)
    b = OrtoolsRH(**search, warm_start=warm)
    ra, rb = simulate(cfg, a), simulate(cfg, b)
    assert ra.complete and ra.tasks_completed == cfg.num_tasks
    assert _comparable(ra) == _comparable(rb)
    assert a.solves == b.solves and a.mispredictions == 0 and a.fallbacks == 0


def test_ortools_rh_falls_back_to_sweep(monkeypatch):
    monkeypatch.setattr(central_module, "ortools_routes", lambda *args, **kwargs: None)
    policy = OrtoolsRH()
    r = simulate(SimConfig(3, 15, hidden=0.5, seed=0), policy)
    assert r.complete and r.tasks_completed == 15
    assert policy.fallbacks == policy.solves > 0


def test_ortools_rh_rejects_bad_limits():
    with pytest.raises(HaloError):
        OrtoolsRH(time_limit=0)
    with pytest.raises(HaloError):
        OrtoolsRH(solution_limit=0)


@pytest.mark.parametrize(
    "cfg",
    [
        SimConfig(3, 15, hidden=0.5, seed=1),
        SimConfig(4, 20, hidden=0.5, crash_fraction=0.25, message_loss=0.3, seed=2),
    ],
)
def test_polish_rh_completes_and_repeats(cfg):
    a, b = PolishRH(iterations=200), PolishRH(iterations=200)
    ra, rb = simulate(cfg, a), simulate(cfg, b)
    assert ra.complete and ra.tasks_completed == cfg.num_tasks and ra.duplicate_arrivals == 0
    assert _comparable(ra) == _comparable(rb)  # an iteration count, not a clock
    assert a.solves > 0 and a.mispredictions == 0


def test_polish_rh_solve_polishes_and_keeps_fixed_routes():
    rng = np.random.default_rng(0)
    ids = np.arange(100, 130)
    tasks, robots = rng.random((30, 2)), np.array([2, 5, 7, 9])
    starts, depots = rng.random((4, 2)), rng.random((4, 2))
    plans = {2: ids[:3], 5: ids[[5, 4]], 7: ids[:0], 9: ids[10:12]}  # 9's will be kept
    fixed = {9: ids[10:12]}

    def solve(iterations):
        out = PolishRH(iterations=iterations).solve(
            ids, tasks, robots, starts, depots, fixed, plans
        )
        routes = [np.searchsorted(ids, out[int(r)]) for r in robots]
        Solution(Instance(tasks, depots, 4, starts=starts), routes).validate()  # each task once
        return out, Solution(Instance(tasks, depots, 4, starts=starts), routes).makespan()

    inst = Instance(tasks, depots, 4, starts=starts)
    initial = [[0, 1, 2], [5, 4], [], [10, 11]]  # the plans in local numbering
    inserted = complete_routes(inst, initial, keep={3})
    m0 = Solution(inst, inserted).makespan()
    (descended, _), (polished, m1) = solve(0), solve(500)
    assert descended[9].tolist() == polished[9].tolist() == ids[10:12].tolist()
    assert m1 < m0  # the insertion alone is far from min-max


def test_polish_rh_rejects_bad_iterations():
    with pytest.raises(HaloError):
        PolishRH(iterations=-1)


def test_ortools_routes_keeps_fixed_routes():
    rng = np.random.default_rng(0)
    inst = Instance(rng.random((12, 2)), rng.random((3, 2)), 3, starts=rng.random((3, 2)))
    fixed = {1: np.array([4, 2, 7]), 2: np.zeros(0, np.int64)}
    routes = ortools_routes(inst, 30.0, solution_limit=10, fixed=fixed, free_unused=False)
    assert routes[1].tolist() == [4, 2, 7] and len(routes[2]) == 0
    Solution(inst, routes).validate()


def test_oracle_instance_puts_robot_i_at_depot_i():
    cfg = SimConfig(5, 20, seed=3)
    inst = oracle_instance(cfg)
    sc = Scenario.sample(cfg)
    assert np.array_equal(inst.robot_depots, sc.depots)
    assert np.array_equal(inst.robot_starts, sc.depots)
    assert np.array_equal(inst.tasks, sc.tasks) and inst.num_robots == 5


def test_oracle_trace_rechecks(tmp_path):
    # hidden tasks, crashes and message loss exist only online: the oracle ignores them
    cfg = SimConfig(4, 30, hidden=0.5, crash_fraction=0.25, message_loss=0.3, seed=2)
    r = oracle_result(cfg, polish_s=0.1, trace=True)
    assert r.status == r.status_local == "ok" and r.complete
    assert r.tasks_completed == r.tasks_total == 30
    assert r.messages == r.messages_delivered == r.duplicate_arrivals == 0
    assert r.replans == 1 and r.replan_ms_mean > 0 and r.method
    path = tmp_path / "trace.json"
    r.write_trace(path)
    tr = json.loads(path.read_text())
    tasks, depots = np.array(tr["tasks"]), np.array(tr["depots"])
    done = sorted(c[0] for c in tr["completions"])
    assert done == list(range(30))
    times = [c[2] for c in tr["completions"]]
    assert times == sorted(times)
    lengths = []
    for i, w in enumerate(tr["waypoints"]):
        w = np.array(w)
        assert w[0, 0] == 0.0
        assert np.allclose(w[0, 1:], depots[i]) and np.allclose(w[-1, 1:], depots[i])
        step = np.hypot(*np.diff(w[:, 1:], axis=0).T)
        assert np.allclose(step, np.diff(w[:, 0]))  # unit speed, never waiting
        lengths.append(float(step.sum()))
    for task, robot, t, x, y in tr["completions"]:
        assert np.allclose([x, y], tasks[task])
        w = np.array(tr["waypoints"][robot])
        hit = np.flatnonzero(np.isclose(w[:, 0], t))
        assert len(hit) and any(np.allclose(w[k, 1:], [x, y]) for k in hit)
    assert math.isclose(r.makespan, max(lengths)) and r.makespan == r.makespan_local
    assert np.allclose(r.distance, lengths)
    assert math.isclose(r.completion_time, max(times)) and r.completion_time < r.makespan
    assert r.completion_time == r.completion_time_local
    assert r.makespan >= oracle_instance(cfg).lower_bound() - 1e-9


def test_oracle_beats_own_route_online():
    for seed in range(3):
        cfg = SimConfig(3, 15, seed=seed)
        oracle = oracle_result(cfg, polish_s=0.1)
        online = simulate(cfg, OwnRoute())
        assert oracle.makespan <= online.makespan


def test_oracle_single_method_and_bad_method():
    r = oracle_result(SimConfig(3, 12, seed=0), method="sweep", polish_s=0.0)
    assert r.method == "sweep" and r.tasks_completed == 12 and r.trace is None
    assert "method" in r.to_dict()
    with pytest.raises(HaloError):
        oracle_result(SimConfig(3, 12, seed=0), method="nope")
