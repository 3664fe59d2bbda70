import json
import math

import numpy as np
import pytest

from halo_vrp.errors import HaloError
from halo_vrp.online import Greedy, OwnRoute, SimConfig, config, get_policy, simulate
from halo_vrp.online.contract import RobotView
from halo_vrp.online.policies.greedy import nearest_chain
from halo_vrp.online.robot.robots import Robots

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
    with pytest.raises(HaloError, match="reference"):
        get_policy("oracle")  # a name the CLI and the bench accept, not a policy


def test_registry_names_build_their_policy():
    from halo_vrp.online.policies.registry import BENCH_DEFAULT, NAMES, REGISTRY

    assert NAMES == (
        "halo", "roster", "halo-local", "own-route", "greedy", "cbba", "ortools-rh",
        "polish-rh", "oracle",
    )  # fmt: skip
    assert BENCH_DEFAULT == tuple(n for n in NAMES if n != "polish-rh")
    for name in NAMES[:-1]:
        assert get_policy(name).name == name and REGISTRY[name].summary
        assert get_policy(name) is not get_policy(name)  # a new one each time


def test_a_policy_needs_only_plan():
    from halo_vrp.online import Policy

    class Nearest(Policy):
        name = "nearest"

        def plan(self, view):
            return Greedy().plan(view)

    # the base class's hooks: no warm-up, no standing orders, not forked (stateless False)
    def comparable(result):  # all but the clock's replanning times
        d = result.to_dict()
        return {k: v for k, v in d.items() if not k.startswith("replan_ms")}

    cfg = SimConfig(**SMALL, seed=2)
    a, b = simulate(cfg, Nearest()), simulate(cfg, Greedy())
    assert a.complete and comparable(a) == comparable(b)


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


def _outcome_fields(outcome):
    d = dict(vars(outcome))
    d.pop("replan_ms")
    d["replans"] = len(outcome.replan_ms)
    d["distance"] = outcome.distance.tolist()
    return {k: "nan" if isinstance(v, float) and math.isnan(v) else v for k, v in d.items()}


@pytest.mark.parametrize("policy", ["greedy", "own-route", "cbba", "halo"])
def test_forked_worlds_match_separate_runs(policy):
    from halo_vrp.online.simulator import _run_forked
    from halo_vrp.online.world import Scenario, World

    for cfg in (
        SimConfig(6, 40, hidden=0.5, comm_radius=0.2, message_loss=0.3, seed=3),
        SimConfig(6, 40, crash_fraction=0.34, comm_radius=0.2, seed=4),
    ):
        pol, scenario = get_policy(policy), Scenario.sample(cfg)
        forked = _run_forked(cfg, pol, scenario)
        apart = [World(cfg, pol, beacon=b, scenario=scenario).run() for b in (True, False)]
        for a, b in zip(forked, apart, strict=True):
            assert _outcome_fields(a) == _outcome_fields(b)


class _LoopRobots(Robots):
    """The per-robot and per-message loops the robot side's vectorised and compiled sensing
    and merging replaced, kept as the reference they must match."""

    def _learn_done(self, i: int, ids: np.ndarray, t: float) -> None:
        kn = self.knowledge
        ids = ids[~kn.known_done[i, ids]]
        if len(ids) == 0:
            return
        plan = self.plans[i]
        if plan and plan[0] in ids:
            self.targets_lost.append((i, plan[0]))
        kn.known_done[i, ids] = True
        kn.done_t[i, ids] = t
        kn.note_news(i, t)

    def see_tasks(self, who, ids, status, where, t):
        kn = self.knowledge
        self.task_xy[ids] = where
        for i in np.unique(who):
            mine = ids[who == i]
            st = status[who == i]
            new = mine[(st == config.ACTIVE) & ~kn.known[i, mine]]
            if len(new):
                kn.known[i, new] = True
                kn.note_news(i, t)
            self._learn_done(i, mine[(st == config.DONE) & kn.known[i, mine]], t)

    def see_robots(self, who, js, positions, t):
        kn, dt = self.knowledge, self.config.dt
        for i in np.unique(who):
            sel = who == i
            seen, p = js[sel], positions[sel]
            if self.orders is not None:
                still = (kn.last_seen[i, seen] >= t - dt - config.EPS) & (
                    np.abs(kn.seen_pos[i, seen] - p).max(axis=1) < config.EPS
                )
                away = np.abs(p - self.fleet_depots[seen]).max(axis=1) > config.EPS
                if not self.beacon and self.orders.rally is not None:
                    away &= np.abs(p - self.orders.rally).max(axis=1) > config.EPS
                new = seen[still & away & ~kn.known_crashed[i, seen]]
                if len(new):
                    kn.known_crashed[i, new] = True
                    kn.crash_t[i] = t
                    kn.note_news(i, t)
            kn.last_seen[i, seen] = t
            kn.seen_pos[i, seen] = p

    def exchange(self, t, src, dst):
        # every message carries what its sender knew before the exchange, and each receiver
        # merges its messages one by one, as a robot process does (Robots.message, Robots.hear)
        self.heard = [[] for _ in self.plans]
        sent = {s: self.message(s) for s in np.unique(src).tolist()}
        inbox: dict[int, list] = {}
        for s, d in zip(src.tolist(), dst.tolist(), strict=True):
            inbox.setdefault(d, []).append(sent[s])
        for d, received in inbox.items():
            self.hear(d, t, received)


@pytest.mark.parametrize("policy", ["greedy", "cbba", "roster", "halo-local"])
def test_world_matches_reference_loops(policy):
    from halo_vrp.online.world import World

    cfg = SimConfig(8, 60, hidden=0.5, comm_radius=0.25, message_loss=0.3, crash_fraction=0.25)
    pol = get_policy(policy)
    for beacon in (True, False):
        worlds = [World(cfg, pol, beacon=beacon, trace=True) for _ in range(2)]
        worlds[1].robots = _LoopRobots(cfg, pol, worlds[1].depots, beacon=beacon)
        a, b = (_outcome_fields(w.run()) for w in worlds)
        assert a == b
        sweeps = [w.robots.knowledge.sweep_start.tolist() for w in worlds]
        assert sweeps[0] == sweeps[1]


def test_a_mission_too_large_for_the_memory_is_one_clear_error(monkeypatch):
    from halo_vrp import memory
    from halo_vrp.online.world import truth as world

    cfg = SimConfig(**SMALL)
    need = world.knowledge_bytes(cfg.num_robots, cfg.num_tasks, 1)
    monkeypatch.setattr(memory, "available_bytes", lambda: need - 1)
    with pytest.raises(HaloError, match="4 robots and 30 tasks, for what the robots know, needs"):
        simulate(cfg, OwnRoute())
    monkeypatch.setattr(memory, "available_bytes", lambda: 100 * need)
    assert simulate(cfg, OwnRoute()).complete


def test_package_names_are_the_functions_after_their_modules_load():
    import importlib

    import halo_vrp
    import halo_vrp.baselines
    import halo_vrp.online

    for package, name, module in ((halo_vrp, "solve", "solve"),
                                  (halo_vrp.online, "simulate", "simulator"),
                                  (halo_vrp.baselines, "polish", "polish")):  # fmt: skip
        importlib.import_module(f"{package.__name__}.{module}")
        assert callable(getattr(package, name)), (package.__name__, name)


@pytest.mark.parametrize("elsewhere", [True, False])
def test_a_task_done_outside_the_plan_replans_only_a_policy_that_asks(elsewhere):
    from halo_vrp.online import Policy
    from halo_vrp.online.world import World

    class First(Policy):
        replans_for_done_elsewhere = elsewhere
        calls = 0

        def plan(self, view):
            First.calls += 1
            return view.task_ids[:1]  # the lowest known outstanding id

    robots = World(SimConfig(2, 10, seed=0), First(), beacon=False).robots
    kn, alive = robots.knowledge, np.arange(2)

    def learn(new=(), done=()):
        kn.known[0, list(new) + list(done)] = True
        kn.known_done[0, list(done)] = True
        robots.decide(alive, 0.0)
        return robots.plans[0], First.calls

    assert learn(new=[3, 5, 7]) == ([3], 1)
    assert learn(done=[5]) == ([3], 2 if elsewhere else 1)  # not in the plan
    calls = First.calls
    assert learn(new=[8]) == ([3], calls + 1)  # a new task
    assert learn(done=[3]) == ([7], calls + 2)  # a task of the plan
    # without replans_for_done_elsewhere a busy robot also replans when it learns of a crash
    # (the crashed robot's tasks are free) and when its plan has run out
    calls = First.calls
    kn.known_crashed[0, 1] = True
    assert learn() == ([7], calls + (not elsewhere))
    robots.plans[0] = []
    assert learn() == ([] if elsewhere else [7], calls + 2 * (not elsewhere))
