import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from halo_vrp.allocator.graph import build_graph
from halo_vrp.errors import HaloError
from halo_vrp.online import OwnRoute, SimConfig, World
from halo_vrp.online.env import HaloParallelEnv

SMALL = SimConfig(num_robots=3, num_tasks=12, seed=0)
# hidden tasks, lossy radio links that actually form, and one robot crashing at t = 0.3
FAULTY = SimConfig(
    4, 12, hidden=0.5, comm_radius=0.3, message_loss=0.2, crash_fraction=0.25, crash_time=0.3
)


def rollout(env, seed, choose):
    """Run one episode; ``choose(obs, rng)`` gives an agent's action. Returns the history."""
    rng = np.random.default_rng(123)
    obs, _ = env.reset(seed=seed)
    history, returns = [obs], dict.fromkeys(env.agents, 0.0)
    while env.agents:
        obs, rew, term, trunc, _ = env.step({a: choose(obs[a], rng) for a in env.agents})
        for a, r in rew.items():
            returns[a] += r
        history.append(obs)
    return history, returns


def noop(obs, rng):
    return len(obs["task_mask"])


def mostly_noop(obs, rng):
    """The no-op four times in five, else a uniformly drawn known task."""
    n = int(obs["task_mask"].sum())
    return int(rng.integers(n)) if n and rng.random() < 0.2 else noop(obs, rng)


@pytest.mark.parametrize("config", [SMALL, FAULTY])
def test_parallel_api(config):
    env = HaloParallelEnv(config, max_tasks=8, max_robots=4)
    with warnings.catch_warnings():
        # the API test only warns about agents missing from (or extra in) a step's dicts
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=1000)
    assert env.outcome is not None and env.outcome.status == "ok"


def test_observations_in_space_and_as_documented():
    env = HaloParallelEnv(FAULTY, max_tasks=8, max_robots=4, k=3)
    obs, _ = env.reset(seed=1)
    steps = neighbours = 0
    while env.agents:
        for a, o in obs.items():
            assert env.observation_space(a).contains(o)
            i = int(a.split("_")[1])
            assert np.allclose(o["robot_xy"][0], env.world.pos[i], atol=1e-6)
            assert np.allclose(o["depot_xy"][0], env.world.depots[i], atol=1e-6)
            nr, nt = int(o["robot_mask"].sum()), int(o["task_mask"].sum())
            assert o["robot_mask"][:nr].all() and o["task_mask"][:nt].all()
            neighbours += nr - 1
            # known tasks nearest first
            d = np.hypot(*(o["task_xy"][:nt] - o["robot_xy"][0]).T)
            assert (np.diff(d) >= -1e-6).all()
            if steps % 10:
                continue
            # task_task is build_graph's on the same arrays (checked every tenth step: torch
            # is slow on graphs this small); the radio and sight masks are the radii's
            g = build_graph(
                o["robot_xy"][None],
                o["depot_xy"][None],
                o["task_xy"][None],
                k=3,
                robot_mask=o["robot_mask"][None].astype(bool),
                task_mask=o["task_mask"][None].astype(bool),
            )
            assert np.array_equal(g.task_task[0].numpy(), o["task_task"].astype(bool))
            rxy, txy = o["robot_xy"][:nr], o["task_xy"][:nt]
            rr = np.hypot(*(rxy[:, None] - rxy[None]).transpose(2, 0, 1)) < FAULTY.comm_radius
            np.fill_diagonal(rr, False)
            tr = np.hypot(*(rxy[:, None] - txy[None]).transpose(2, 0, 1)) < FAULTY.obs_radius
            assert np.array_equal(o["robot_robot"][:nr, :nr].astype(bool), rr)
            assert np.array_equal(o["task_robot"][:nr, :nt].astype(bool), tr)
            assert not o["robot_robot"][nr:].any() and not o["task_robot"][:, nt:].any()
        obs, *_ = env.step(
            {a: mostly_noop(o, np.random.default_rng(steps)) for a, o in obs.items()}
        )
        steps += 1
    assert neighbours > 0  # the radio view was exercised


def test_random_rollout_completes_every_task():
    env = HaloParallelEnv(SMALL)
    _, returns = rollout(env, seed=0, choose=mostly_noop)
    assert env.outcome.status == "ok"
    assert env.world.completed == SMALL.num_tasks
    # the shared reward sums to minus the completion time
    for r in returns.values():
        assert math.isclose(r, -env.outcome.completion_time, rel_tol=1e-9)


def test_same_seed_same_trajectory():
    a, ra = rollout(HaloParallelEnv(SMALL), seed=4, choose=mostly_noop)
    b, rb = rollout(HaloParallelEnv(SMALL), seed=4, choose=mostly_noop)
    assert len(a) == len(b) and ra == rb
    for oa, ob in zip(a, b, strict=True):
        assert oa.keys() == ob.keys()
        for agent in oa:
            for key in oa[agent]:
                assert np.array_equal(oa[agent][key], ob[agent][key])
    c, _ = HaloParallelEnv(SMALL).reset(seed=5)
    assert not np.array_equal(a[0]["robot_0"]["depot_xy"], c["robot_0"]["depot_xy"])


@pytest.mark.parametrize("seed", [0, 3])
def test_noop_replays_the_world(seed):
    env = HaloParallelEnv(SMALL, max_tasks=16)
    # a no-op is any index past the known tasks: the last one, or one just past them
    rollout(
        env, seed=seed, choose=lambda o, rng: int(o["task_mask"].sum()) + int(rng.random() < 0.5)
    )
    reference = World(replace(SMALL, seed=seed), OwnRoute(), beacon=True).run()
    assert env.outcome.completion_time == reference.completion_time
    assert env.outcome.completions == reference.completions
    assert np.array_equal(env.outcome.distance, reference.distance)


def test_go_to_action_heads_for_the_task():
    env = HaloParallelEnv(SMALL)
    obs, _ = env.reset(seed=0)
    w, dt = env.world, SMALL.dt
    for agent, o in obs.items():
        i, n = int(agent.split("_")[1]), int(o["task_mask"].sum())
        if n < 2:
            continue
        # the farthest known task, not the one the world's plan heads for
        j = n - 1 if env.choices(agent)[n - 1] != w.robots.plans[i][0] else n - 2
        task = env.choices(agent)[j]
        before = math.dist(w.pos[i], w.tasks[task])
        assert before > dt
        env.step({agent: j})
        assert math.isclose(math.dist(w.pos[i], w.tasks[task]), before - dt, rel_tol=1e-9)
        assert w.robots.plans[i][0] == task
        return
    pytest.fail("no robot knew two tasks")


def test_crashed_robot_leaves_the_agents():
    env = HaloParallelEnv(FAULTY)
    env.reset(seed=0)
    crashed = {f"robot_{i}" for i in np.flatnonzero(np.isfinite(env.world.crash_times))}
    assert len(crashed) == 1
    seen_termination = False
    while env.agents:
        live = set(env.agents)
        _, _, term, trunc, _ = env.step({})
        assert set(term) == live
        for a in crashed & live:
            if term[a] and not env.outcome:
                seen_termination = True
                assert a not in env.agents and len(env.agents) == 3
                assert env.world.t >= FAULTY.crash_time
    assert seen_termination and env.outcome.status == "ok"


def test_truncation_at_max_time():
    env = HaloParallelEnv(SimConfig(2, 50, max_time=0.2, seed=0))
    env.reset()
    steps = 0
    while env.agents:
        _, rew, term, trunc, _ = env.step({})
        steps += 1
    assert steps == 20 and env.outcome.status == "max_time"
    assert all(trunc.values()) and not any(term.values())
    assert math.isclose(rew["robot_0"], -0.01)
    with pytest.raises(HaloError):
        env.step({})


def test_spaces_cached_and_sized():
    env = HaloParallelEnv(SMALL, max_tasks=10, max_robots=5)
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
        assert env.action_space(a).n == 11
        assert env.observation_space(a)["task_robot"].shape == (5, 10)
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]
    assert env.metadata["name"] == "halo_online_v0"
    with pytest.raises(HaloError):
        HaloParallelEnv(SMALL, max_tasks=0)
