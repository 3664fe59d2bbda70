"""The online world: the truth of a mission, and the physics, sensing and radio around robots.

One ``World`` is one mission under one of two endings:

- ``beacon=True``: robots never decide by themselves that the mission is over; when the last
  task is done a beacon reaches every alive robot at that exact moment and each drives straight
  home. The run stops there and the homing legs are computed exactly.
- ``beacon=False`` (the local rule): robot ``i`` goes home when it knows no outstanding task and
  either it knows all ``N`` tasks done, or its coverage (its own sightings and what messages
  told it) shows every cell seen since the last moment a task may have appeared as far as it
  knows (it looked everywhere and found nothing; ``Knowledge.proof_start``): tasks appear
  only at the start and at the first ``H`` completions, and messages carry when each known task
  was done. It keeps sensing
  and listening at home and leaves again if it learns of an outstanding task or of a
  completion. The run stops when every task is done and every alive robot is
  home; if every alive robot is home (two steps running, nothing learned) with tasks left, it
  stops flagged ``"incomplete"``. Either world stops flagged ``"max_time"`` at ``config.max_time``.

The world keeps the truth (where robots and tasks are, what is done, who crashed) and hands the
robot side (``halo_vrp.online.robot.robots.Robots``) only observations. A step at time ``t``:
crashed robots drop out; every alive robot senses (tasks within ``obs_radius``, and the places of
known tasks now gone), then alive robots within ``comm_radius`` swap what they knew at the start of
the exchange (each directed message lost with probability ``p``); robots whose knowledge changed
replan; every robot spends ``dt`` of travel along its plan, then toward its exploration cell or
home. Arrivals are resolved in time order: the first arrival does the task (and a hidden task
appears), a later one is a duplicate arrival.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp import memory
from halo_vrp.online.config import ACTIVE, DONE, EPS, HIDDEN, SimConfig
from halo_vrp.online.contract import Policy
from halo_vrp.online.forks import fork
from halo_vrp.online.result import Outcome, record_frame
from halo_vrp.online.robot.knowledge import CoverageGrid, sightings
from halo_vrp.online.robot.robots import Robots
from halo_vrp.online.world.radio import Radio
from halo_vrp.online.world.scenario import Scenario
from halo_vrp.online.world.tracks import cut_track, extend_track, track_length


def knowledge_bytes(m: int, n: int, cells: int) -> int:
    """About the peak memory of the fleet's knowledge in a run of ``m`` robots, ``n`` tasks and
    ``cells`` coverage cells, in bytes.

    Per robot and task: ``known``, ``known_done``, ``planned_for`` (1 byte each), ``done_t``,
    ``claim_by``, ``claim_t`` (8 each); per robot pair 25 bytes, per robot and cell 8. A run
    holds the world, a fork of it (``halo_vrp.online.simulator``) and a step's copy of the
    senders' rows (``Knowledge.merge``): three times that.
    """
    return 3 * (27 * m * n + 25 * m * m + 8 * m * cells)


class World:
    """One mission of ``config`` under ``policy``; see the module docstring for the rules.

    The truth below is public: the environment (``halo_vrp.online.env``) reads it, and a
    caller may rewrite ``robots.plans`` between ``begin_step`` and ``end_step``.

    Parameters
    ----------
    config
        The mission.
    policy
        Plans each robot's route from its ``RobotView``.
    beacon
        Which ending (module docstring).
    trace
        Record waypoints and completions.
    scenario
        The random draws; sampled from ``config`` when ``None``.
    robots
        The robot side; by default every robot's, in this process (``Robots``). A robot
        process's stand-in (``halo_vrp.online.runtime``) takes the same calls.

    Attributes
    ----------
    robots
        The robot side (``Robots``): all it learns comes from this world's observations.
    t, pos, alive
        The time, every robot's position (shape ``(M, 2)``) and which robots are alive.
    status, done_by, done_time
        Shape ``(N,)``: each task's state (``HIDDEN``, ``ACTIVE``, ``DONE``), who did it and
        when.
    """

    def __init__(
        self,
        config: SimConfig,
        policy: Policy,
        *,
        beacon: bool,
        trace: bool = False,
        scenario: Scenario | None = None,
        robots: Robots | None = None,
    ) -> None:
        self.config, self.policy, self.beacon = config, policy, beacon
        sc = scenario or Scenario.sample(config)
        m, n = config.num_robots, config.num_tasks
        self.depots, self.tasks = sc.depots, sc.tasks
        self.crash_times = sc.crash_times.copy()  # a silent robot process crashes its robot
        self.grid = CoverageGrid(config.obs_radius)
        need = knowledge_bytes(m, n, len(self.grid))
        memory.require(need, f"a mission of {m} robots and {n} tasks, for what the robots know,")
        self.t = 0.0
        self.status = np.full(n, HIDDEN, dtype=np.int8)
        self.status[: config.num_initial] = ACTIVE
        self.next_hidden = config.num_initial
        self.done_by = np.full(n, -1, dtype=np.int64)
        self.done_time = np.full(n, np.inf)  # when each task was done
        self.completed = 0
        self.last_completion = 0.0
        self.alive = self.crash_times > 0.0
        self._alive = np.flatnonzero(self.alive)
        self.task_tree = cKDTree(self.tasks)
        self.pos = self.depots.copy()
        self.at_home = np.zeros(m, dtype=bool)  # home after deciding the mission over
        self.home_time = np.zeros(m)
        self.radio = Radio(config)
        self.robots = robots or Robots(config, policy, self.depots, beacon=beacon)
        # what the outcome reports
        self.distance = np.zeros(m)
        self.duplicates = 0
        self.taken = 0  # targets a robot learned done by another robot (or found done)
        self.trace = trace
        self.waypoints = [[(0.0, float(x), float(y))] for x, y in self.pos] if trace else None
        self.completions: list[tuple[int, int, float, float, float]] = []
        self.frames: list[dict] | None = [] if trace else None
        self._tree, self._tree_t = None, None  # _fleet_tree's cache
        self._news_before, self._idle_steps = 0, 0  # news at the step's start; steps idle at home
        self.on_step = None  # called with the time after every step (a progress bar's hook)

    def fork(self) -> World:
        """An independent copy of this world, to run on from here as ``run`` would (the
        scenario and the policy shared)."""
        return fork(self)

    # ---------------------------------------------------------------- run
    def run(self) -> Outcome:
        """Simulate to the end of the mission (module docstring) and report it."""
        while True:
            self.begin_step()
            outcome = self.end_step()
            if outcome is not None:
                return outcome
            if self.on_step is not None:
                self.on_step(self.t)

    def begin_step(self) -> None:
        """First half of a step: crashed robots drop out, then sense, communicate and replan.

        Afterwards ``robots.plans`` holds each alive robot's route for this step's motion and
        ``robots.heard`` (length ``M``) the robots whose message reached each robot; a caller
        may rewrite ``robots.plans`` (to known outstanding tasks) before ``end_step``. ``run``
        is exactly ``begin_step`` then ``end_step`` until the latter returns an outcome.
        """
        robots = self.robots
        for i in robots.rejoined():  # a robot process restarted after it went silent
            self.crash_times[i] = np.inf
            self.alive[i] = True
        self.alive &= self.crash_times > self.t
        alive = np.flatnonzero(self.alive)
        self._alive = alive
        self._news_before = robots.news
        robots.sense(self.t, alive, self.pos[alive], *self._sightings(alive))
        alive = self._silence(alive)
        self._count_taken()
        robots.exchange(self.t, *self.radio.deliveries(self.pos, alive))
        self._count_taken()
        if self.policy.central:
            # a central planner (e.g. OR-Tools receding horizon) knows every active and done
            # task, and each robot's view holds every other alive robot as a neighbour
            robots.tell_everything(alive, self.status, self.done_time, self.tasks)
        robots.decide(alive, self.t)
        self._silence(alive)
        self._count_taken()  # a robot process reports what it learned with its answer
        self.at_home &= robots.going_home  # a robot that leaves home again is not home

    def _silence(self, alive: np.ndarray) -> np.ndarray:
        """The alive robots but those that went silent (their processes stopped answering,
        ``robots.silent``): those crash now, where they stand."""
        gone = [i for i in self.robots.silent if self.alive[i]]
        if not gone:
            return alive
        self.crash_times[gone] = self.t
        self.alive[gone] = False
        self._alive = np.flatnonzero(self.alive)
        return self._alive

    def _sightings(self, alive: np.ndarray) -> tuple[tuple, tuple | None]:
        """What alive robots (shape ``(a,)``) see within ``obs_radius``: the appeared tasks, as flat
        ``(who, task, state, where)`` arrays, and, when the robot side watches them, the robots
        (``(who, robot, where)``; crashed ones included)."""
        r = self.config.obs_radius
        who, ids = sightings(self.task_tree.query_ball_point(self.pos[alive], r), alive)
        state = self.status[ids]
        seen = state != HIDDEN
        who, ids, state = who[seen], ids[seen], state[seen]
        tasks = (who, ids, state, self.tasks[ids])
        if not self.robots.watches_robots:
            return tasks, None
        who, js = sightings(self._fleet_tree().query_ball_point(self.pos[alive], r), alive)
        other = js != who
        who, js = who[other], js[other]
        return tasks, (who, js, self.pos[js])

    def _count_taken(self) -> None:
        """Count the targets robots learned done that another robot did."""
        for i, j in self.robots.targets_lost:
            self.taken += int(self.done_by[j] != i)
        self.robots.targets_lost.clear()

    def _fleet_tree(self) -> cKDTree:
        """A KD-tree over every robot's position (crashed ones included), built once a step."""
        if self._tree_t != self.t:
            self._tree, self._tree_t = cKDTree(self.pos), self.t
        return self._tree

    def end_step(self) -> Outcome | None:
        """Second half of a step: move, resolve arrivals, advance the clock, test the ending.

        Returns
        -------
        Outcome or None
            The mission's outcome if it ended in this step (module docstring), else ``None``.
        """
        cfg = self.config
        # after sensing, messages and replanning, before moving uses the plans up
        record_frame(self.frames, self.t, self.robots.known, self.robots.plans)
        arrivals: list[tuple[float, int, int]] = []
        steps = {int(i): self._move(int(i), arrivals) for i in self._alive}
        self._resolve(arrivals)
        if self.beacon and self.completed == cfg.num_tasks:
            return self._beacon_end(steps)
        for i, pts in steps.items():
            self.distance[i] += track_length(pts)
            if self.trace:
                extend_track(self.waypoints[i], pts)
        self.t += cfg.dt
        return self._test_end()

    # ---------------------------------------------------------------- motion
    def _move(self, i: int, arrivals: list[tuple[float, int, int]]) -> list[tuple]:
        """Robot ``i`` travels for one step along its plan, then toward the cell it explores,
        its waiting place or home; appends its arrivals ``(t, i, task)`` to ``arrivals`` and
        returns its track over the step (time-stamped points)."""
        robots = self.robots
        t = self.t
        budget = min(self.config.dt, max(0.0, self.crash_times[i] - t))
        x, y = self.pos[i]
        points = [(t, float(x), float(y))]
        plan, k, explore = robots.plans[i], 0, None
        while budget > EPS:
            if k < len(plan):
                target = self.tasks[plan[k]]
            elif robots.going_home[i]:
                target = self.depots[i]
            else:
                if explore is None:
                    todo = robots.explore(i, self.t)
                    # nothing of its own left to explore before it may roam: it waits
                    if todo is None:
                        explore = robots.wait_point(i)
                    else:
                        explore = self.grid.nearest(np.array([x, y]), todo)
                    if explore is None:
                        break
                target = explore
            dx, dy = target[0] - x, target[1] - y
            d = float(np.hypot(dx, dy))
            if d <= budget:
                x, y, t, budget = float(target[0]), float(target[1]), t + d, budget - d
                if d > 0:
                    points.append((t, x, y))
                if k < len(plan):
                    arrivals.append((t, i, plan[k]))
                    k += 1
                    continue
                if robots.going_home[i] and not self.at_home[i]:
                    self.at_home[i] = True
                    self.home_time[i] = t
                break
            x, y, t = x + dx / d * budget, y + dy / d * budget, t + budget
            points.append((t, x, y))
            budget = 0.0
        self.pos[i] = (x, y)
        return points

    def _resolve(self, arrivals: list[tuple[float, int, int]]) -> None:
        """Arrivals ``(t, robot, task)`` in time order: the first does the task; then each robot
        learns what it reached."""
        reached: dict[int, tuple[list[int], list[float]]] = {}
        for t, i, j in sorted(arrivals):
            if self.status[j] == ACTIVE:
                self.status[j] = DONE
                self.done_by[j] = i
                self.done_time[j] = t
                self.completed += 1
                self.last_completion = t
                self.completions.append((j, i, t, float(self.tasks[j, 0]), float(self.tasks[j, 1])))
                if self.next_hidden < self.config.num_tasks:
                    self.status[self.next_hidden] = ACTIVE
                    self.next_hidden += 1
            else:
                self.duplicates += 1
                self.taken += 1
            tasks, times = reached.setdefault(i, ([], []))
            tasks.append(j)
            times.append(t)
        for i, (tasks, times) in reached.items():
            self.robots.reached(i, tasks, times)

    # ---------------------------------------------------------------- the end
    def _test_end(self) -> Outcome | None:
        """After the clock moved: the local rule's end, or the safety stop (module docstring)."""
        if not self.beacon:
            survivors = np.flatnonzero(self.alive & (self.crash_times > self.t))
            if not self.at_home[survivors].all():
                self._idle_steps = 0
            elif self.completed == self.config.num_tasks:
                end = max(self.last_completion, float(self.home_time[survivors].max()))
                return self._outcome(end, "ok")
            else:
                # every survivor home with tasks left: give up after two steps learning nothing
                idle = self.robots.news == self._news_before
                self._idle_steps = self._idle_steps + 1 if idle else 0
                if self._idle_steps >= 2:
                    return self._outcome(float("nan"), "incomplete")
        # the safety stop (max_time > dt: it cannot fire before the first step)
        if self.t >= self.config.max_time - EPS:
            return self._outcome(float("nan"), "max_time")
        return None

    def _beacon_end(self, steps: dict[int, list[tuple]]) -> Outcome:
        """Stop at the last completion ``t_c``; every robot alive then drives straight home."""
        tc = self.last_completion
        end = tc
        for i, pts in steps.items():
            pts = cut_track(pts, tc)
            if self.crash_times[i] > tc:
                p, home = np.array(pts[-1][1:]), self.depots[i]
                leg = float(np.hypot(*(home - p)))
                stop = min(tc + leg, self.crash_times[i])
                if stop - tc > EPS:
                    s = (stop - tc) / leg
                    q = p + s * (home - p)
                    pts = [*pts, (stop, float(q[0]), float(q[1]))]
                if self.crash_times[i] > tc + leg:
                    end = max(end, tc + leg)
            self.distance[i] += track_length(pts)
            if self.trace:
                extend_track(self.waypoints[i], pts)
        return self._outcome(end, "ok")

    def _outcome(self, end: float, status: str) -> Outcome:
        return Outcome(
            end_time=end,
            completion_time=self.last_completion
            if self.completed == self.config.num_tasks
            else float("nan"),
            status=status,
            tasks_completed=self.completed,
            distance=self.distance.copy(),
            replan_ms=self.robots.replan_ms,
            messages=self.radio.messages,
            messages_delivered=self.radio.delivered,
            duplicate_arrivals=self.duplicates,
            targets_taken_by_others=self.taken,
            waypoints=self.waypoints,
            completions=self.completions,
            frames=self.frames,
        )
