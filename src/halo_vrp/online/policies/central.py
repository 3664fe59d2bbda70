"""The central comparison method: OR-Tools min-max routing, re-solved over a receding horizon.

``OrtoolsRH`` is the paper's central baseline. It is a *central* policy (its ``central``
attribute is true; see ``halo_vrp.online.world.World``): every robot's view holds all
active tasks and every other alive robot. The simulator calls it whenever the set of
outstanding tasks changes, that is, at completions (and when a hidden task appears with one).
Every robot replanning at one step asks for the same problem, so the policy solves it once
(cached on time, task ids, robot ids and positions) and hands each robot its own route.

The problem solved is the min-max one of ``halo_vrp.baselines.ortools_routes``: one vehicle
per alive robot, starting where the robot is and ending at its own depot, arc costs the scaled
distances, and a global span cost on the distance dimension so the longest route dominates. The
search is ``PATH_CHEAPEST_ARC`` then guided local search, stopped by a short wall-time limit
(and optionally after a number of solutions, which makes it independent of the machine's speed).
Like the offline baseline, the span-cost model is known to leave robots unused on large
problems (beyond about 100 tasks); that is OR-Tools' behaviour and is kept as is. If OR-Tools
finds no solution within the limit, the policy falls back to the deterministic sweep baseline
(``halo_vrp.baselines.solve_sweep``) and counts it in ``OrtoolsRH.fallbacks``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from halo_vrp.baselines.insertion import complete_routes
from halo_vrp.baselines.ortools_minmax import ortools_routes
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.online.contract import Policy, RobotView


@dataclass
class OrtoolsRH(Policy):
    """OR-Tools receding horizon: one central min-max solve per replanning step.

    The robots are the ego robot and its neighbours (in a central world: every alive robot),
    starting at their current positions and ending at their depots; the tasks are all those in
    the view (every active task). A robot with no task still counts its way home. The solve is
    cached, so all robots replanning at one step share it; each gets its own route.

    The simulator replans a robot only when its outstanding tasks changed since its last plan,
    so a robot that alone completed tasks in the last step keeps its plan. The policy predicts
    those robots (from the task set each was last planned for, and how much of that plan it has
    since done) and keeps their remaining routes fixed in the solve, where they still count in
    the span; otherwise the solve could hand their tasks to no one. ``mispredictions``
    counts steps where the prediction missed (0 with ``halo_vrp.online.world.World``).

    Parameters
    ----------
    time_limit
        OR-Tools' wall-time limit per solve.
    solution_limit
        Optional cap on the solutions OR-Tools' search visits; with it (and a time limit that is
        not reached) runs are reproducible whatever the machine's speed.
    span_coefficient
        Global span cost coefficient (100, as in the offline baseline).
    warm_start
        Start each solve's local search from the robots' current plans (tasks no one plans
        inserted where they lengthen the longest route least) instead of from OR-Tools'
        cheapest-arc construction, so the search carries on across replans. On by default
        (``ortools-rh``): re-solving from scratch in 0.2 s leaves most robots unused and
        measured a mean makespan of 8.88 at (10, 100) against 1.47 warm.

    Attributes
    ----------
    solves
        OR-Tools solves made (cache misses).
    fallbacks
        Solves where OR-Tools found nothing in time and the sweep baseline planned instead.
    mispredictions
        Steps where the robots called differed from those the solve left free.
    """

    time_limit: float = 0.2
    solution_limit: int | None = None
    span_coefficient: int = 100
    warm_start: bool = True
    solves: int = field(default=0, init=False)
    fallbacks: int = field(default=0, init=False)
    mispredictions: int = field(default=0, init=False)
    _key: tuple | None = field(default=None, init=False, repr=False)
    _time: float = field(default=-np.inf, init=False, repr=False)
    _plans: dict[int, np.ndarray] = field(default_factory=dict, init=False, repr=False)
    _free: frozenset = field(default=frozenset(), init=False, repr=False)
    _called: set = field(default_factory=set, init=False, repr=False)
    # robot -> (task ids it was last planned for, the plan it was given)
    _given: dict[int, tuple[frozenset, tuple]] = field(default_factory=dict, init=False, repr=False)
    name: ClassVar[str] = "ortools-rh"
    central: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not self.time_limit > 0:
            raise HaloError(f"time limit must be positive, got {self.time_limit}")
        if self.solution_limit is not None and self.solution_limit < 1:
            raise HaloError(f"solution limit must be at least 1, got {self.solution_limit}")

    def plan(self, view: RobotView) -> np.ndarray:
        ego = int(view.robot)
        if len(view.task_ids) == 0:
            return np.zeros(0, dtype=np.int64)
        if view.time < self._time:  # a new mission (simulate runs two worlds in turn)
            self._close_step()
            self._given.clear()
            self._key = None
        self._time = float(view.time)
        robots = np.concatenate([[ego], view.neighbour_ids]).astype(np.int64)
        positions = np.concatenate([view.position[None], view.neighbour_positions])
        depots = np.concatenate([view.depot[None], view.neighbour_depots])
        current = [None, *view.neighbour_plans]
        order = np.argsort(robots, kind="stable")
        key = (
            float(view.time),
            view.task_ids.tobytes(),
            robots[order].tobytes(),
            positions[order].tobytes(),
            depots[order].tobytes(),
        )
        if key != self._key:
            self._close_step()
            fixed = self._fixed(view.task_ids, robots, current)
            plans = None
            if self.warm_start:
                mine = self._given.get(ego, (None, ()))[1]
                plans = [np.asarray(mine, np.int64), *current[1:]]
                plans = {int(r): plans[k] for k, r in enumerate(robots)}
            self._plans = self.solve(
                view.task_ids, view.task_positions, robots[order], positions[order],
                depots[order], fixed, plans,
            )  # fmt: skip
            self._free = frozenset(int(r) for r in robots) - set(fixed)
            self._key = key
        self._called.add(ego)
        plan = self._plans[ego].copy()
        self._given[ego] = (frozenset(view.task_ids.tolist()), tuple(plan.tolist()))
        return plan

    def _close_step(self) -> None:
        if self._key is not None and self._called != self._free:
            self.mispredictions += 1
        self._called = set()

    def _fixed(self, task_ids, robots, current) -> dict[int, np.ndarray]:
        """The robots, other than the ego, that the simulator will not replan this step."""
        tasks = frozenset(task_ids.tolist())
        fixed = {}
        for r, cur in zip(robots[1:], current[1:], strict=True):
            last = self._given.get(int(r))
            if last is None:
                continue
            planned_for, given = last
            cur = tuple(cur.tolist())
            done = len(given) - len(cur)
            if done < 0 or given[done:] != cur or not tasks.issuperset(cur):
                continue
            if planned_for - set(given[:done]) == tasks:
                fixed[int(r)] = np.asarray(cur, dtype=np.int64)
        return fixed

    def solve(self, task_ids, task_positions, robots, positions, depots, fixed, plans):
        """Each robot's route (task ids) for one step: ``robots`` (ids, ascending) start at
        ``positions`` and end at ``depots`` (shape ``(R, 2)``); ``fixed`` robots keep their
        routes; ``plans`` (robot -> task ids, or ``None``) warm-start the search."""
        # robot i at depot i: one depot row per robot makes ``i mod K`` the identity
        inst = Instance(task_positions, depots, len(robots), starts=positions, name="ortools-rh")
        local = {int(t): k for k, t in enumerate(task_ids)}
        slot = {int(r): k for k, r in enumerate(robots)}
        locks = {
            slot[r]: np.array([local[int(t)] for t in route], np.int64)
            for r, route in fixed.items()
        }
        initial = None
        if plans is not None:
            initial = [[local[int(t)] for t in plans[int(r)] if int(t) in local] for r in robots]
            initial = complete_routes(inst, initial, keep=set(locks))
        self.solves += 1
        routes = ortools_routes(
            inst, self.time_limit, self.solution_limit, self.span_coefficient, locks, False,
            initial,
        )  # fmt: skip
        if routes is None:
            routes = self._fallback(inst, locks)
        return {int(r): task_ids[route] for r, route in zip(robots, routes, strict=True)}

    def _fallback(self, inst: Instance, locks: dict[int, np.ndarray]) -> list[np.ndarray]:
        """The sweep baseline over the robots left free and the tasks not in a fixed route."""
        from halo_vrp.baselines import solve_sweep

        self.fallbacks += 1
        free, rest, sub = _unlocked(inst, locks, "ortools-rh-fallback")
        routes = [locks.get(i, np.zeros(0, np.int64)) for i in range(inst.num_robots)]
        if sub is not None:
            for i, route in zip(free, solve_sweep(sub).routes, strict=True):
                routes[i] = rest[route]
        return routes


def _unlocked(
    inst: Instance, locks: dict[int, np.ndarray], name: str
) -> tuple[list[int], np.ndarray, Instance | None]:
    """The robots without a locked route, the tasks outside the locked routes (indices into
    ``inst.tasks``, ascending) and the instance of just those robots and tasks (``None`` when
    no task is left)."""
    free = [i for i in range(inst.num_robots) if i not in locks]
    taken = np.concatenate([np.zeros(0, np.int64), *locks.values()])
    rest = np.setdiff1d(np.arange(inst.num_tasks), taken)
    if len(rest) == 0:
        return free, rest, None
    sub = Instance(
        inst.tasks[rest],
        inst.robot_depots[free],
        len(free),
        starts=inst.robot_starts[free],
        name=name,
    )
    return free, rest, sub


@dataclass
class PolishRH(OrtoolsRH):
    """Central receding horizon with this project's min-max polish in place of OR-Tools.

    The same central world, cache and prediction of the robots the simulator will not replan
    as ``OrtoolsRH``; each solve starts from the robots' current plans, inserts the tasks
    no one plans where they lengthen the longest route least (``complete_routes``), and runs
    ``halo_vrp.baselines.polish.polish`` for a fixed number of iterations (a count, not a
    clock: runs repeat bit for bit on any machine). The robots the simulator will not replan
    keep their routes and stay out of the polish. It scales where OR-Tools' span-cost model
    does not (past about 100 tasks it leaves robots unused), so it is the central reference
    at every fleet of Table II: what coordinating every robot with every active task known the
    moment it appears is worth.

    Parameters
    ----------
    iterations
        Polish iterations per solve.
    """

    iterations: int = 1000
    name: ClassVar[str] = "polish-rh"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.iterations < 0:
            raise HaloError(f"iterations must be non-negative, got {self.iterations}")
        self.warm_start = True  # the polish needs a start; the current plans are it

    def solve(self, task_ids, task_positions, robots, positions, depots, fixed, plans):
        from halo_vrp.baselines.polish import polish, short_ruin_size
        from halo_vrp.budget import Budget
        from halo_vrp.solution import Solution

        inst = Instance(task_positions, depots, len(robots), starts=positions, name="polish-rh")
        local = {int(t): k for k, t in enumerate(task_ids)}
        slot = {int(r): k for k, r in enumerate(robots)}
        keep = {slot[r] for r in fixed}
        initial = [[local[int(t)] for t in plans[int(r)] if int(t) in local] for r in robots]
        for r, route in fixed.items():
            initial[slot[r]] = [local[int(t)] for t in route]
        routes = complete_routes(inst, initial, keep=keep)
        free, rest, sub = _unlocked(inst, {i: routes[i] for i in keep}, "polish-rh")
        if len(free) > 1 and sub is not None:
            # the free robots over the tasks left to them, in local numbering
            back = np.full(inst.num_tasks, -1, np.int64)
            back[rest] = np.arange(len(rest))
            start = Solution(sub, [back[routes[i]] for i in free])
            self.solves += 1
            steps = Budget.steps(self.iterations)
            better = polish(start, steps, max_removed=short_ruin_size(sub.num_tasks))
            for i, route in zip(free, better.routes, strict=True):
                routes[i] = rest[route]
        return {int(r): task_ids[route] for r, route in zip(robots, routes, strict=True)}
