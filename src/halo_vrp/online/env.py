"""A PettingZoo ``ParallelEnv`` over the online simulator: each robot may pick its next task.

The environment drives one ``World`` (policy
``OwnRoute``, ending ``config.beacon``) one step at a time. An
environment step is the second half of a world step (move, resolve arrivals, test the ending)
followed by the first half of the next (crashes, sensing, messages, own-route replanning), so
every observation shows a robot's knowledge at the moment it acts on it::

    reset:  World(...).begin_step()                      -> observations
    step:   apply actions; end_step(); begin_step()      -> observations, rewards, ...

When every action is the no-op the environment replays ``World(config, OwnRoute(),
beacon=config.beacon).run()`` exactly.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from halo_vrp.errors import HaloError

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError:  # an optional extra: only this module needs them
    raise HaloError("the PettingZoo environment needs: pip install 'halo-vrp[env]'") from None
from halo_vrp.online.config import SimConfig
from halo_vrp.online.policies.own_route import OwnRoute
from halo_vrp.online.result import Outcome
from halo_vrp.online.world import World


class HaloParallelEnv(ParallelEnv):
    """The online mission as a parallel multi-agent environment, one agent per robot.

    Parameters
    ----------
    config
        The mission; ``reset(seed=s)`` replaces its seed by ``s`` (that seed then stands for
        later resets without one), ``reset()`` replays the current seed.
    max_tasks
        ``T``: tasks in an observation (the nearest known ones) and "go to" actions.
    max_robots
        ``R``: robots in an observation, the ego robot and up to ``R - 1`` radio neighbours.
    k
        Each observed task is linked to its ``min(k, T - 1)`` nearest observed tasks.

    Notes
    -----
    Agents are ``"robot_0" .. "robot_{M-1}"``.

    **Observation** of robot ``i``, its local graph as a ``gymnasium.spaces.Dict`` of
    zero-padded arrays, coordinates in the world's unit square (float32), 0/1 masks int8:

    - ``robot_xy``, ``depot_xy`` ``(R, 2)``, ``robot_mask`` ``(R,)``: row 0 is robot ``i``,
      then the robots whose message reached it this step, by index.
    - ``task_xy`` ``(T, 2)``, ``task_mask`` ``(T,)``: the outstanding tasks ``i`` knows of
      (seen or heard of, not known done), nearest first (ties by task id), the first ``T``.
    - ``task_robot`` ``(R, T)``: robot row sees task column (closer than ``obs_radius``).
    - ``robot_robot`` ``(R, R)``: the two robots are closer than ``comm_radius``.
    - ``task_task`` ``(T, T)``: column task is one of the ``k`` nearest of row task.

    ``task_task`` is the task graph ``halo_vrp.allocator.graph.build_graph`` (the graph the learned
    allocator reads) builds from these coordinates; the other two masks are the radio and sight
    relations at the mission's radii (that graph, with every robot seeing every task, has them
    all true).

    **Action** of robot ``i``, ``Discrete(T + 1)``:

    - ``j`` with ``task_mask[j] == 1``: go to task ``task_xy[j]`` next. The robot's plan becomes
      that task followed by the rest of its current own-route plan, in that plan's order. The
      override stands until the robot's knowledge changes and the world replans it.
    - any other ``j`` (``T`` is always one): no-op; the world's plan, or when the robot knows no
      outstanding task its exploration (or homing), goes on.

    An agent missing from the action dict takes the no-op.

    **Reward**: shared, every live agent gets minus the simulated time the step took: ``dt``,
    except the last step of a beacon world, which stops at the last completion. An episode's
    return is then minus the mission's completion time (beacon world) or its end time.

    **Terminations**: every agent when the mission ends (beacon world: all tasks done; local
    rule: done and home, or ``"incomplete"``); a robot when it has crashed, which removes it
    from ``agents``. **Truncations**: every agent when the clock reaches
    ``config.max_time``.

    Attributes
    ----------
    world
        The ``World`` of the current episode (``None`` before the first reset).
    outcome
        The world's ``Outcome`` once the episode ended, else
        ``None``.
    """

    metadata = {"name": "halo_online_v0", "render_modes": []}

    def __init__(
        self, config: SimConfig, max_tasks: int = 64, max_robots: int = 16, k: int = 8
    ) -> None:
        if max_tasks < 1 or max_robots < 1 or k < 0:
            raise HaloError(
                f"need max_tasks >= 1, max_robots >= 1, k >= 0; got {max_tasks}, {max_robots}, {k}"
            )
        self.config, self.max_tasks, self.max_robots, self.k = config, max_tasks, max_robots, k
        self.possible_agents = [f"robot_{i}" for i in range(config.num_robots)]
        self.agents: list[str] = []
        self.world: World | None = None
        self.outcome: Outcome | None = None
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        # PettingZoo wants the very same space object on every call (space seeding relies on
        # it); one per agent so seeding one agent's space leaves the others alone
        self._obs_spaces = {a: self._make_observation_space() for a in self.possible_agents}
        # seeded from the mission, so a run of sampled actions is repeatable
        self._act_spaces = {
            a: spaces.Discrete(max_tasks + 1, seed=(1000 * config.seed + i) % 2**32)
            for i, a in enumerate(self.possible_agents)
        }
        self._choices: dict[str, np.ndarray] = {}  # agent -> task ids in observation order

    def _make_observation_space(self) -> spaces.Dict:
        r, t = self.max_robots, self.max_tasks

        def xy(n: int) -> spaces.Box:
            return spaces.Box(0.0, 1.0, (n, 2), dtype=np.float32)

        return spaces.Dict(
            {
                "robot_xy": xy(r),
                "depot_xy": xy(r),
                "robot_mask": spaces.MultiBinary(r),
                "task_xy": xy(t),
                "task_mask": spaces.MultiBinary(t),
                "task_robot": spaces.MultiBinary([r, t]),
                "robot_robot": spaces.MultiBinary([r, r]),
                "task_task": spaces.MultiBinary([t, t]),
            }
        )

    def observation_space(self, agent: str) -> spaces.Dict:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act_spaces[agent]

    # ---------------------------------------------------------------- episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start the mission of ``config`` (seed replaced by ``seed`` if given).

        Returns
        -------
        observations, infos
            Dicts keyed by the alive agents; infos are empty.
        """
        if seed is not None:
            self.config = replace(self.config, seed=int(seed))
        self.world = World(self.config, OwnRoute(), beacon=self.config.beacon)
        self.outcome = None
        self.world.begin_step()
        self.agents = [a for a in self.possible_agents if self.world.alive[self._index[a]]]
        return {a: self._observe(a) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]):
        """Apply ``actions``, finish this world step and begin the next (module docstring).

        Returns
        -------
        observations, rewards, terminations, truncations, infos
            Dicts keyed by the agents live before the step (a finished agent's last
            observation included); infos are empty.
        """
        w = self.world
        if w is None or not self.agents:
            raise HaloError("the episode is over (or never began): call reset()")
        live = list(self.agents)
        for agent, action in actions.items():
            if agent in self._index and agent in live:
                self._apply(agent, int(action))
        t0 = w.t
        self.outcome = w.end_step()
        ended = truncated = False
        if self.outcome is None:
            w.begin_step()
            elapsed = w.t - t0
        else:
            truncated = self.outcome.status == "max_time"
            ended = not truncated
            # the beacon ending leaves the clock at the step's start and stops at the last
            # completion; every other ending has advanced the clock by dt
            beacon_end = w.beacon and self.outcome.status == "ok"
            elapsed = (w.last_completion if beacon_end else w.t) - t0
        over = ended or truncated
        terminations = {a: ended or not w.alive[self._index[a]] for a in live}
        truncations = {a: truncated for a in live}
        self.agents = [a for a in live if not (over or terminations[a])]
        observations = {a: self._observe(a) for a in live}
        rewards = {a: -float(elapsed) for a in live}
        return observations, rewards, terminations, truncations, {a: {} for a in live}

    def choices(self, agent: str) -> np.ndarray:
        """Task ids of ``agent``'s last observation, in its order: action ``j`` goes to the
        ``j``-th (shape ``(n,)``, int64, ``n <= max_tasks``)."""
        return self._choices[agent]

    def _apply(self, agent: str, action: int) -> None:
        """Put the chosen task first in the robot's plan; other actions are the no-op."""
        choices = self._choices[agent]
        if not 0 <= action < len(choices):
            return
        i, task = self._index[agent], int(choices[action])
        plans = self.world.robots.plans
        plans[i] = [task, *(j for j in plans[i] if j != task)]

    def _observe(self, agent: str) -> dict[str, np.ndarray]:
        # what the robot knows (the robot side), where robots and tasks are (the world)
        w, cfg, i = self.world, self.config, self._index[agent]
        kn = w.robots.knowledge
        robots = [i, *sorted(w.robots.heard[i])[: self.max_robots - 1]]
        ids = np.flatnonzero(kn.known[i] & ~kn.known_done[i])
        dist = np.hypot(*(w.tasks[ids] - w.pos[i]).T)
        ids = ids[np.argsort(dist, kind="stable")][: self.max_tasks]
        self._choices[agent] = ids
        nr, nt = len(robots), len(ids)
        robot_xy = np.zeros((self.max_robots, 2), dtype=np.float32)
        depot_xy = np.zeros_like(robot_xy)
        task_xy = np.zeros((self.max_tasks, 2), dtype=np.float32)
        # motion stays in the square up to float rounding; the clip keeps the Box honest
        robot_xy[:nr] = np.clip(w.pos[robots], 0.0, 1.0)
        depot_xy[:nr] = w.depots[robots]
        task_xy[:nt] = w.tasks[ids]
        robot_mask = np.arange(self.max_robots) < nr
        task_mask = np.arange(self.max_tasks) < nt
        robot_robot, task_robot, task_task = _adjacency(
            robot_xy[:nr], task_xy[:nt], cfg.comm_radius, cfg.obs_radius, self.k
        )
        return {
            "robot_xy": robot_xy,
            "depot_xy": depot_xy,
            "robot_mask": robot_mask.astype(np.int8),
            "task_xy": task_xy,
            "task_mask": task_mask.astype(np.int8),
            "task_robot": _pad(task_robot, self.max_robots, self.max_tasks),
            "robot_robot": _pad(robot_robot, self.max_robots, self.max_robots),
            "task_task": _pad(task_task, self.max_tasks, self.max_tasks),
        }


def _pad(mask: np.ndarray, rows: int, cols: int) -> np.ndarray:
    out = np.zeros((rows, cols), dtype=np.int8)
    out[: mask.shape[0], : mask.shape[1]] = mask
    return out


def _adjacency(
    robots: np.ndarray, tasks: np.ndarray, comm_radius: float, obs_radius: float, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The radio, sight and task-graph masks of one unpadded observation, in numpy.

    The task graph is ``halo_vrp.allocator.graph.build_graph``'s; ``build_graph`` itself costs
    milliseconds a call in torch on graphs this small, which an environment stepping every robot
    every ``dt`` cannot afford, and the test suite checks the two agree.

    Parameters
    ----------
    robots
        Shape ``(m, 2)``.
    tasks
        Shape ``(n, 2)``.

    Returns
    -------
    robot_robot, task_robot, task_task
        Shapes ``(m, m)``, ``(m, n)``, ``(n, n)``, bool: ``|l_i - l_u| < comm_radius`` for ``i !=
        u``; ``|l_i - t_j| < obs_radius``; ``u`` among the ``min(k, n - 1)`` nearest other tasks of
        ``j``.
    """
    robot_robot = np.hypot(*(robots[:, None] - robots[None]).transpose(2, 0, 1)) < comm_radius
    np.fill_diagonal(robot_robot, False)
    task_robot = np.hypot(*(robots[:, None] - tasks[None]).transpose(2, 0, 1)) < obs_radius
    n = len(tasks)
    task_task = np.zeros((n, n), dtype=bool)
    kk = min(k, n - 1)
    if kk > 0:
        d = np.hypot(*(tasks[:, None] - tasks[None]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        near = np.argsort(d, axis=1, kind="stable")[:, :kk]
        np.put_along_axis(task_task, near, True, axis=1)
    return robot_robot, task_robot, task_task
