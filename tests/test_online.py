import json
import math
from dataclasses import replace

import numpy as np
import pytest

from halo_vrp.errors import HaloError
from halo_vrp.online import Greedy, OwnRoute, SimConfig, config, get_policy, simulate
from halo_vrp.online.contract import RobotView
from halo_vrp.online.policies.greedy import nearest_chain
from halo_vrp.online.robot import knowledge
from halo_vrp.online.robot.knowledge import CoverageGrid, Knowledge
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


def _nearest_chain_reference(start, points):
    """The plain loop :func:`nearest_chain` compiles: one ``argmin`` per step."""
    left = np.ones(len(points), dtype=bool)
    order, here = [], start
    for _ in range(len(points)):
        j = int(np.argmin(np.where(left, np.hypot(*(points - here).T), np.inf)))
        order.append(j)
        left[j] = False
        here = points[j]
    return order


def test_nearest_chain_matches_reference():
    rng = np.random.default_rng(0)
    for k in (1, 2, 7, 60, 400):
        start, points = rng.random(2), rng.random((k, 2))
        assert nearest_chain(start, points).tolist() == _nearest_chain_reference(start, points)
    # ties (repeated points, a lattice seen from its centre) go to the lower index
    ticks = np.arange(5) / 4.0
    lattice = np.stack(np.meshgrid(ticks, ticks), axis=-1).reshape(-1, 2)
    for points in (np.repeat(lattice, 2, axis=0), lattice[::-1].copy()):
        start = np.array([0.5, 0.5])
        assert nearest_chain(start, points).tolist() == _nearest_chain_reference(start, points)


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
                away = np.abs(p - self.roster[seen]).max(axis=1) > config.EPS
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


def _random_knowledge(rng, m=7, n=25, cells=9):
    """A fleet's knowledge in a random but consistent state (done tasks known, bounds on
    them finite), with ties in claim times."""
    kn = Knowledge(m, n, cells)
    kn.known[:] = rng.random((m, n)) < 0.4
    kn.known_done[:] = kn.known & (rng.random((m, n)) < 0.5)
    kn.done_t[kn.known_done] = rng.choice([0.3, 0.5, 0.9], size=int(kn.known_done.sum()))
    kn.coverage[:] = np.where(rng.random((m, cells)) < 0.5, rng.random((m, cells)), -np.inf)
    kn.known_crashed[:] = rng.random((m, m)) < 0.1
    claimed = rng.random((m, n)) < 0.5
    kn.claim_by[claimed] = rng.integers(0, m, size=int(claimed.sum()))
    kn.claim_t[claimed] = rng.choice([0.1, 0.2], size=int(claimed.sum()))
    return kn


@pytest.mark.parametrize("seed", range(5))
def test_a_batch_of_messages_merges_as_they_would_one_by_one_in_any_order(seed):
    rng = np.random.default_rng(seed)
    m, tau = 7, 0.2
    kn = _random_knowledge(rng, m)
    # robots 0-3 wait together and hear each other (a group the batch pools), the others apart
    pos = np.vstack([np.full((4, 2), 0.5), rng.random((m - 4, 2))])
    pairs = [(s, d) for s in range(m) for d in range(m) if s != d]
    pairs = [p for p in pairs if (p[0] < 4 and p[1] < 4) or rng.random() < 0.4]
    src, dst = (np.array(x, dtype=np.int64) for x in zip(*pairs, strict=True))
    batch, single = kn.fork(), kn.fork()
    batch.merge(src, dst, 1.0, pos, tau)
    messages = {s: kn.message(s) for s in range(m)}
    for e in rng.permutation(len(src)):
        single.merge_message(messages[src[e]], dst[e], 1.0)
    for name in (*knowledge.CARRIED, "crash_t", "sweep_start"):
        assert np.array_equal(getattr(batch, name), getattr(single, name)), name


def test_local_proof_runs_from_the_last_time_a_task_may_have_appeared():
    from halo_vrp.online.world import World

    def proof_start(hidden, done_t, crash_t=0.0):
        robots = World(SimConfig(2, 10, hidden=hidden, seed=0), OwnRoute(), beacon=False).robots
        kn = robots.knowledge
        known = np.isfinite(done_t)
        kn.known[0], kn.known_done[0], kn.done_t[0] = known, known, done_t
        kn.crash_t[0] = crash_t
        return robots.proof_start(0)

    bounds = np.array([0.4, 0.1, 0.9, 0.3] + [np.inf] * 6)
    # nothing hidden: no task can appear after the start, whatever completions it learns of
    assert proof_start(0.0, bounds) == 0.0
    # three hidden tasks, four known completions: the third-earliest one spawned the last
    assert proof_start(0.3, bounds) == 0.4
    # five hidden tasks, four known: another may still appear; from the latest known one
    assert proof_start(0.5, bounds) == 0.9
    assert proof_start(0.5, np.full(10, np.inf)) == 0.0
    # a crash it learned of restarts the proof
    assert proof_start(0.0, bounds, crash_t=1.5) == 1.5


def test_messages_carry_when_tasks_were_done():
    from halo_vrp.online.world import World

    world = World(SimConfig(3, 10, comm_radius=0.2, seed=0), OwnRoute(), beacon=False)
    world.pos[:] = [0.5, 0.5]
    kn = world.robots.knowledge
    kn.known[0, 4] = kn.known_done[0, 4] = True
    kn.done_t[0, 4] = 0.7  # robot 0 did it then
    kn.known[1, 4] = kn.known_done[1, 4] = True
    kn.done_t[1, 4] = 1.5  # robot 1 saw it gone then
    world.robots.move_to(np.arange(3), world.pos)
    world.robots.exchange(2.0, *world.radio.deliveries(world.pos, np.arange(3)))
    # robot 2 learns the tighter bound, robot 1 tightens its own, robot 0 keeps its own
    assert kn.done_t[:, 4].tolist() == [0.7, 0.7, 0.7]
    assert kn.known_done[2, 4]


def test_a_mission_too_large_for_the_memory_is_one_clear_error(monkeypatch):
    from halo_vrp.online.world import mission as world

    cfg = SimConfig(**SMALL)
    need = world.knowledge_bytes(cfg.num_robots, cfg.num_tasks, 1)
    monkeypatch.setattr(world, "available_bytes", lambda: need - 1)
    with pytest.raises(HaloError, match="4 robots and 30 tasks needs about"):
        simulate(cfg, OwnRoute())
    monkeypatch.setattr(world, "available_bytes", lambda: 100 * need)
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
