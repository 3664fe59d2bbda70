from dataclasses import replace

import numpy as np
import pytest

from halo_vrp.online import (
    HaloLocal,
    OwnRoute,
    RobotView,
    Roster,
    SimConfig,
    get_policy,
    simulate,
)


def _view(**kw) -> RobotView:
    rng = np.random.default_rng(0)
    base = dict(
        time=0.0,
        robot=0,
        position=np.array([0.5, 0.5]),
        depot=np.array([0.2, 0.2]),
        task_ids=np.arange(10, 22),
        task_positions=rng.random((12, 2)),
        obs_radius=0.3,
        comm_radius=0.05,
    )
    base.update(kw)
    return RobotView(**base)


def test_alone_halo_local_is_own_route():
    view = _view()
    assert np.array_equal(HaloLocal().plan(view), OwnRoute().plan(view))


def test_share_splits_with_neighbours():
    view = _view(
        neighbour_ids=np.array([3]),
        neighbour_positions=np.array([[0.52, 0.5]]),
        neighbour_depots=np.array([[0.9, 0.9]]),
        neighbour_plans=(np.zeros(0, np.int64),),
        neighbour_links=np.zeros((1, 1), bool),
    )
    mine = view.task_ids[HaloLocal().share(view)]
    assert len(np.unique(mine)) == len(mine) and set(mine) <= set(view.task_ids)
    assert 0 < len(mine) < len(view.task_ids)  # the neighbour is predicted to take a share


def test_silent_robot_nearer_to_a_task_takes_it():
    tasks = np.array([[0.45, 0.5], [0.7, 0.5], [0.1, 0.9]])
    view = _view(
        task_ids=np.array([4, 5, 6]),
        task_positions=tasks,
        silent_positions=np.array([[0.72, 0.5]]),
        silent_depots=np.array([[0.9, 0.9]]),
    )
    # task 5 is nearer to the silent robot, which sees it: the ego leaves it
    local = HaloLocal()
    assert set(local.plan(view)) == {4, 6}
    # out of its sight (r = 0.01) the ego cannot count on it
    assert set(local.plan(replace(view, obs_radius=0.01))) == {4, 5, 6}
    # without silent nodes the ego takes everything
    alone = replace(view, silent_positions=np.zeros((0, 2)), silent_depots=np.zeros((0, 2)))
    assert set(local.plan(alone)) == {4, 5, 6}


@pytest.mark.parametrize("name", ["halo", "roster", "halo-local"])
@pytest.mark.parametrize("hidden", [0.0, 0.5])
def test_halo_online_completes_every_task(name, hidden):
    cfg = SimConfig(5, 30, hidden=hidden, comm_radius=0.3, seed=3)
    r = simulate(cfg, get_policy(name))
    assert r.complete and r.tasks_completed == 30
    assert r.makespan >= r.completion_time > 0


@pytest.mark.parametrize("name", ["halo", "roster"])
def test_roster_prior_finds_a_crashed_owners_tasks(name):
    # 2 of 5 robots crash at t = 0.05: their parts of the square are left to the others,
    # who take them over once the owners are overdue
    cfg = SimConfig(5, 30, crash_fraction=0.4, crash_time=0.05, seed=5)
    r = simulate(cfg, get_policy(name))
    assert r.complete and r.tasks_completed == 30


def _roster_view(time: float, robot: int = 0) -> RobotView:
    fleet_depots = np.array([[0.1, 0.1], [0.9, 0.9]])
    tasks = np.array([[0.15, 0.2], [0.2, 0.1], [0.85, 0.8], [0.9, 0.75]])
    return _view(
        time=time,
        robot=robot,
        position=fleet_depots[robot],
        depot=fleet_depots[robot],
        task_ids=np.arange(4),
        task_positions=tasks,
        fleet_depots=fleet_depots,
        num_tasks=4,
    )


def test_roster_prior_splits_by_owner_then_helps_the_overdue():
    from halo_vrp.online.policies.prior import roster_prior

    policy = Roster(prior="halo")
    prior = roster_prior(np.array([[0.1, 0.1], [0.9, 0.9]]), 4)
    assert prior.owners(_roster_view(0.0).task_positions).tolist() == [0, 0, 1, 1]
    assert set(policy.plan(_roster_view(0.0, robot=0))) == {0, 1}
    assert set(policy.plan(_roster_view(0.0, robot=1))) == {2, 3}
    # robot 0 with only robot 1's tasks left: nothing until robot 1 is overdue, then both
    only_theirs = replace(_roster_view(0.0), task_ids=np.array([2, 3]))
    only_theirs = replace(only_theirs, task_positions=_roster_view(0.0).task_positions[2:])
    assert len(policy.plan(only_theirs)) == 0
    late = replace(only_theirs, time=1.01 * policy.patience * prior.lengths[1])
    assert set(policy.plan(late)) == {2, 3}


def test_an_idle_robot_takes_the_known_tasks_close_to_it():
    # robot 0 has done its part and stands at (0.75, 0.85); robot 1's tasks 2 and 3 lie 0.11
    # and 0.18 away; a reach of 0.3 mean task spacings (1 / sqrt(4)) is 0.15
    view = replace(_roster_view(0.0), task_ids=np.array([2, 3]), position=np.array([0.75, 0.85]))
    view = replace(view, task_positions=_roster_view(0.0).task_positions[2:])
    assert Roster(prior="halo", idle_reach=0.3).plan(view).tolist() == [2]
    assert len(Roster(prior="halo", idle_reach=0).plan(view)) == 0
    # a robot with tasks of its own does not reach for others'
    assert set(Roster(prior="halo", idle_reach=10).plan(_roster_view(0.0, robot=0))) == {0, 1}


def test_roster_prior_is_a_partition_and_repeatable():
    from halo_vrp.online.policies.prior import _prior, roster_prior

    depots = np.random.default_rng(1).random((7, 2))
    pts = np.random.default_rng(2).random((500, 2))
    a = roster_prior(depots, 60).owners(pts)
    _prior.cache_clear()
    b = roster_prior(depots, 60).owners(pts)
    assert np.array_equal(a, b) and a.min() >= 0 and a.max() < 7
    orders = Roster(prior="halo").standing_orders(depots, pts, 60)
    assert (orders.cells.sum(axis=0) == 1).all()  # every cell has exactly one owner
    assert (orders.roam_after >= orders.wake_times.max()).all()


def test_roster_owner_is_the_nearest_virtual_task_owner():
    from scipy.spatial import cKDTree

    from halo_vrp.online.policies.prior import roster_prior

    prior = roster_prior(np.random.default_rng(3).random((12, 2)), 200)
    pts = np.concatenate([np.random.default_rng(4).random((2000, 2)), [[0, 0], [1, 1], [0, 1]]])
    nearest = cKDTree(prior.grid).query(pts)[1]
    assert np.array_equal(prior.owners(pts), prior.labels[nearest])


def test_bad_halo_options_are_refused():
    from halo_vrp.errors import HaloError

    with pytest.raises(HaloError, match="roster prior"):
        Roster(prior="nope")
    with pytest.raises(HaloError, match="patience"):
        Roster(prior="halo", patience=0)
    with pytest.raises(HaloError, match="roster"):
        Roster(prior="halo").plan(_view())  # a view without the fleet's roster


def test_halo_online_same_seed_same_result():
    cfg = SimConfig(5, 30, comm_radius=0.3, message_loss=0.3, crash_fraction=0.2, seed=4)
    a, b = simulate(cfg, "halo").to_dict(), simulate(cfg, "halo").to_dict()
    for d in (a, b):
        d.pop("replan_ms_mean"), d.pop("replan_ms_p95")
    assert a == b and a["tasks_completed"] == 30


def test_robots_spot_crashed_robots_they_see():
    from halo_vrp.online.world import World

    # r = 1.5 covers the square: every robot sees every other one
    cfg = SimConfig(5, 30, obs_radius=1.5, crash_fraction=0.4, crash_time=0.05, seed=5)
    world = World(cfg, get_policy("halo"), beacon=True)
    for _ in range(10):
        world.begin_step()
        assert world.end_step() is None
    crashed = np.isfinite(world.crash_times)
    alive = np.flatnonzero(~crashed)
    # every survivor takes the two crashed robots for crashed, and no survivor for crashed
    assert world.robots.knowledge.known_crashed[np.ix_(alive, np.flatnonzero(crashed))].all()
    assert not world.robots.knowledge.known_crashed[:, alive].any()


def _pair_view(robot: int, memory=None, plans=None, ids=range(6)) -> RobotView:
    """Robots 0 and 1 of a two-robot fleet side by side, hearing each other, knowing alike."""
    fleet_depots = np.array([[0.1, 0.1], [0.9, 0.9]])
    tasks = np.array([[0.15, 0.2], [0.2, 0.1], [0.85, 0.8], [0.9, 0.75], [0.5, 0.45], [0.45, 0.6]])
    here = np.array([[0.5, 0.5], [0.53, 0.5]])
    plans = plans or {0: np.zeros(0, np.int64), 1: np.zeros(0, np.int64)}
    other = 1 - robot
    ids = np.asarray(list(ids))
    return _view(
        robot=robot,
        position=here[robot],
        depot=fleet_depots[robot],
        task_ids=ids,
        task_positions=tasks[ids],
        neighbour_ids=np.array([other]),
        neighbour_positions=here[other][None],
        neighbour_depots=fleet_depots[other][None],
        neighbour_plans=(plans[other],),
        neighbour_links=np.zeros((1, 1), bool),
        fleet_depots=fleet_depots,
        num_tasks=6,
        plan=plans[robot],
        memory=memory,
    )


@pytest.mark.parametrize("prior", ["halo", "sweep"])
def test_robots_that_know_alike_plan_alike(prior):
    policy = Roster(prior=prior)
    plans = [set(policy.plan(_pair_view(i)).tolist()) for i in (0, 1)]
    # both run the joint plan on the same knowledge: the routes are disjoint and cover all
    assert plans[0].isdisjoint(plans[1]) and plans[0] | plans[1] == set(range(6))
    # alone, each holds its part of the prior's split
    alone = [set(policy.share(_pair_view(i)).tolist()) for i in (0, 1)]
    assert alone[0].isdisjoint(alone[1]) and alone[0] | alone[1] == set(range(6))


def test_a_joint_plan_stands_until_its_pool_gains_a_task(monkeypatch):
    from halo_vrp.online.policies import roster as halo

    calls = []
    routes = halo.joint_routes
    monkeypatch.setattr(halo, "joint_routes", lambda *a: calls.append(1) or routes(*a))
    policy, memory = Roster(prior="halo", on_the_way=0), [{}, {}]
    first = [policy.plan(_pair_view(i, memory[i])) for i in (0, 1)]
    assert len(calls) == 1  # the second robot's call meets the first's result
    plans = {0: first[0], 1: first[1]}
    # task 4 is done and both plans went out: the plans stand, no polish
    again = [policy.plan(_pair_view(i, memory[i], plans, ids=[0, 1, 2, 3, 5])) for i in (0, 1)]
    assert [a.tolist() for a in again] == [[x for x in f if x != 4] for f in first]
    assert len(calls) == 1
    # robot 1 never planned this pool before: the pair shares it out again
    policy.plan(_pair_view(1, {}, plans, ids=[0, 1, 2, 3, 5]))
    assert len(calls) == 2


def test_members_of_a_radio_group_with_the_same_knowledge_make_the_same_joint_plan():
    from halo_vrp.online.world import World

    cfg = SimConfig(8, 60, comm_radius=0.3, seed=4)
    world = World(cfg, Roster(), beacon=True)
    compared = 0

    def outstanding(plans, done):  # a member that kept its plan still lists what is done since
        return [tuple(x for x in seq if not done[x]) for seq in plans]

    robots, kn = world.robots, world.robots.knowledge
    for _ in range(200):
        world.begin_step()
        for i in range(cfg.num_robots):
            for j in robots.heard[i]:
                a, b = robots.memory[i].get("joint"), robots.memory[j].get("joint")
                same = all(
                    np.array_equal(x[i], x[j])
                    for x in (kn.known, kn.known_done, kn.claim_by, kn.claim_t)
                )
                if a is not None and b is not None and np.array_equal(a[0], b[0]) and same:
                    compared += 1
                    done = kn.known_done[i]
                    assert outstanding(a[1], done) == outstanding(b[1], done), (world.t, i, j)
        if world.end_step() is not None:
            break
    assert compared > 0


def test_a_handed_over_task_stays_with_its_new_holder():
    # robot 1's plan last held task 0 (in robot 0's part): robot 0 leaves it, robot 1 keeps it
    claims = np.array([1, -1, -1, -1])
    policy = Roster(prior="halo", on_the_way=0)
    assert set(policy.plan(replace(_roster_view(0.0, robot=0), claims=claims))) == {1}
    assert set(policy.plan(replace(_roster_view(0.0, robot=1), claims=claims))) == {0, 2, 3}


def test_others_tasks_on_the_way_are_taken():
    from halo_vrp.online.policies.prior import roster_prior

    fleet_depots = np.array([[0.1, 0.1], [0.9, 0.9]])
    # robot 0 heads home from (0.6, 0.6) to its task at (0.2, 0.2); (0.55, 0.55) lies on the
    # way, (0.9, 0.75) does not; both are robot 1's
    tasks = np.array([[0.2, 0.2], [0.55, 0.55], [0.9, 0.75]])
    assert roster_prior(fleet_depots, 3).owners(tasks).tolist() == [0, 1, 1]
    view = _view(
        position=np.array([0.6, 0.6]),
        depot=fleet_depots[0],
        task_ids=np.array([7, 8, 9]),
        task_positions=tasks,
        fleet_depots=fleet_depots,
        num_tasks=3,
    )
    assert Roster(prior="halo").plan(view).tolist() == [8, 7]
    assert Roster(prior="halo", on_the_way=0).plan(view).tolist() == [7]


def test_plans_are_claims_passed_on_by_messages():
    from halo_vrp.online.world import World

    cfg = SimConfig(2, 20, comm_radius=1.5, seed=2)
    world = World(cfg, Roster(prior="halo", on_the_way=0), beacon=True)
    world.begin_step()
    plans = [list(p) for p in world.robots.plans]
    assert world.end_step() is None
    world.begin_step()
    claim_by = world.robots.knowledge.claim_by
    for i, j in ((0, 1), (1, 0)):
        assert plans[j] and (claim_by[i, plans[j]] == j).all()
        assert (claim_by[j, plans[j]] == j).all()


class _NoRally(Roster):
    """HALO whose robots wait at their depots in both worlds (no rally point)."""

    def standing_orders(self, fleet_depots, centres, num_tasks):
        return replace(super().standing_orders(fleet_depots, centres, num_tasks), rally=None)


def test_rally_changes_only_the_ending_without_beacon():
    from halo_vrp.online.world import World

    cfg = SimConfig(6, 40, seed=2)
    a, b = simulate(cfg, Roster(prior="halo")), simulate(cfg, _NoRally(prior="halo"))
    for r in (a, b):
        assert r.complete and r.tasks_completed == 40
    # the beacon world waits at the depots either way
    assert (a.makespan, a.completion_time) == (b.makespan, b.completion_time)
    # without it, robots with nothing to do wait together at the centre of the square
    world = World(cfg, Roster(prior="halo"), beacon=False, trace=True)
    world.run()
    assert any(p[1:] == (0.5, 0.5) for track in world.waypoints for p in track)
    world = World(cfg, Roster(prior="halo"), beacon=True, trace=True)
    world.run()
    assert not any(p[1:] == (0.5, 0.5) for track in world.waypoints for p in track)


def test_a_crashed_robot_in_sight_is_silent():
    """halo-local cannot tell a crashed robot from a silent one: both are in sight, unheard."""
    from halo_vrp.online.world import Scenario, World

    cfg = SimConfig(3, 10, comm_radius=0.0, obs_radius=0.3, seed=0)
    depots = np.array([[0.5, 0.5], [0.6, 0.5], [0.95, 0.95]])
    tasks = np.random.default_rng(0).random((10, 2))
    scenario = Scenario(depots, tasks, np.array([np.inf, 0.0, np.inf]))  # robot 1 never moves
    world = World(cfg, HaloLocal(), beacon=True, scenario=scenario)
    world.begin_step()
    view = world.robots._view(0, np.ones(10, dtype=bool), world.t, np.flatnonzero(world.alive))
    assert not world.alive[1]
    assert view.silent_positions.tolist() == [[0.6, 0.5]]  # robot 2 is out of sight


def test_a_robot_helps_a_holder_whose_route_is_longer_than_its_own_plus_the_detour():
    fleet_depots = np.array([[0.1, 0.1], [0.9, 0.9]])
    # robot 1 holds every task: one 0.22 from robot 0, the others far around the square
    tasks = np.array(
        [[0.55, 0.65], [0.9, 0.1], [0.1, 0.9], [0.8, 0.5], [0.5, 0.95], [0.95, 0.3], [0.3, 0.95]]
    )
    view = _view(
        position=np.array([0.45, 0.45]),
        depot=fleet_depots[0],
        task_ids=np.arange(7),
        task_positions=tasks,
        fleet_depots=fleet_depots,
        num_tasks=100,  # a task spacing of 0.1: the margin is 0.5, the idle reach 0.1
        claims=np.ones(7, np.int64),
    )
    assert Roster().plan(view).tolist() == [0]
    assert len(Roster(help_margin=0).plan(view)) == 0
    # with only that task, robot 1's route (0.86) is no longer than robot 0's detour (0.94)
    alone = replace(
        view, task_ids=np.arange(1), task_positions=tasks[:1], claims=np.ones(1, np.int64)
    )
    assert len(Roster().plan(alone)) == 0


def test_the_replans_news_outside_the_plan_skips_would_mostly_keep_the_plan():
    """Replays a run: where only tasks outside a robot's plan were done, ``plan`` (run anyway,
    on a copy of the robot's memory) returns the plan kept in most cases; the rest are
    help and tasks on the way, taken up at the robot's next replan."""
    import copy

    from halo_vrp.online.world import World

    policy = get_policy("roster")
    world = World(SimConfig(10, 100, seed=3), policy, beacon=True)
    robots, kn = world.robots, world.robots.knowledge
    decide, kept, skipped = robots.decide, 0, 0

    def replaying(alive, t):
        nonlocal kept, skipped
        news = ((kn.known & ~kn.known_done) != robots.planned_for).any(axis=1)
        before = list(robots.plans)
        decide(alive, t)
        outstanding = kn.known & ~kn.known_done
        for i in alive.tolist():
            if news[i] and before[i] and robots.plans[i] is before[i]:
                view = robots._view(i, outstanding[i], t, alive)
                view = replace(view, memory=copy.deepcopy(view.memory))
                skipped += 1
                kept += policy.plan(view).tolist() == robots.plans[i]

    robots.decide = replaying
    assert world.run().tasks_completed == 100
    assert skipped > 50 and kept >= 0.85 * skipped, (kept, skipped)
