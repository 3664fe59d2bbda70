"""The online world: tasks appearing, robots sensing, talking, replanning and moving.

One ``World`` is one mission under one of two endings:

- ``beacon=True``: robots never decide by themselves that the mission is over; when the last
  task is done a beacon reaches every alive robot at that exact moment and each drives straight
  home. The run stops there and the homing legs are computed exactly.
- ``beacon=False`` (the local rule): robot ``i`` goes home when it knows no outstanding task and
  either it knows all ``N`` tasks done, or its coverage (its own sightings and what messages
  told it) shows every cell seen since the last moment a task may have appeared as far as it
  knows (it looked everywhere and found nothing; ``MissionEnd.proof_start``): tasks appear
  only at the start and at the first ``H`` completions, and messages carry when each known task
  was done. It keeps sensing
  and listening at home and leaves again if it learns of an outstanding task or of a
  completion. The run stops when every task is done and every alive robot is
  home; if every alive robot is home (two steps running, nothing learned) with tasks left, it
  stops flagged ``"incomplete"``. Either world stops flagged ``"max_time"`` at ``config.max_time``.

A step at time ``t``: crashed robots drop out; every alive robot senses (tasks within ``r``, and
the places of known tasks now gone), then alive robots within ``tau`` swap what they knew at the
start of the exchange (each directed message lost with probability ``p``); robots whose
knowledge changed replan; every robot spends ``dt`` of travel along its plan, then toward its
exploration cell or home. Arrivals are resolved in time order: the first arrival does the task
(and a hidden task appears), a later one is a duplicate arrival.
"""

from __future__ import annotations

import copy
import os
import time as clock

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.errors import HaloError
from halo_vrp.online.config import SimConfig
from halo_vrp.online.contract import Policy, RobotView
from halo_vrp.online.ending import MissionEnd
from halo_vrp.online.knowledge import CoverageGrid
from halo_vrp.online.motion import Motion, extend_track, track_length
from halo_vrp.online.radio import Radio
from halo_vrp.online.result import Outcome, record_frame
from halo_vrp.online.scenario import ACTIVE, DONE, HIDDEN, Scenario
from halo_vrp.online.sensing import Sensing

__all__ = ["ACTIVE", "DONE", "HIDDEN", "Outcome", "Scenario", "World"]


def knowledge_bytes(m: int, n: int, cells: int) -> int:
    """About the peak memory of the fleet's knowledge in a run of ``m`` robots, ``n`` tasks and
    ``cells`` coverage cells, in bytes.

    Per robot and task: ``known``, ``known_done``, ``planned_for`` (1 byte each), ``done_t``,
    ``claim_by``, ``claim_t`` (8 each); per robot pair 25 bytes, per robot and cell 8. A run
    holds the world, a fork of it (``halo_vrp.online.simulator``) and a step's copy of the
    senders' rows (``deliver``): three times that.
    """
    return 3 * (27 * m * n + 25 * m * m + 8 * m * cells)


def available_bytes() -> int:
    """Memory this process may still take, in bytes (Linux ``MemAvailable``, else free pages)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _ids(seq) -> np.ndarray:
    """Task ids (a list or tuple of ints) as an int64 array, shape ``(len(seq),)``.

    ``fromiter`` skips the per-element type discovery of ``np.array``: views carry every
    neighbour's plan, up to ``N`` ids each, at every replan.
    """
    return np.fromiter(seq, dtype=np.int64, count=len(seq))


class World(Sensing, Radio, Motion, MissionEnd):
    """One mission of ``config`` under ``policy``; see the module docstring for the rules.

    Its parts live in their own modules: ``Sensing``,
    ``Radio``, ``Motion`` and
    ``MissionEnd``. The state below is public: the environment
    (``halo_vrp.online.env``) reads it, and a caller may rewrite ``plans`` between
    ``begin_step`` and ``end_step``.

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
    """

    def __init__(
        self,
        config: SimConfig,
        policy: Policy,
        *,
        beacon: bool,
        trace: bool = False,
        scenario: Scenario | None = None,
    ) -> None:
        self.config, self.policy, self.beacon = config, policy, beacon
        sc = scenario or Scenario.sample(config)
        m, n = config.num_robots, config.num_tasks
        self.depots, self.tasks, self.crash_times = sc.depots, sc.tasks, sc.crash_times
        self.grid = CoverageGrid(config.obs_radius)
        need, have = knowledge_bytes(m, n, len(self.grid)), available_bytes()
        if need > have:
            raise HaloError(
                f"a mission of {m} robots and {n} tasks needs about {need / 2**30:.1f} GiB for "
                f"what the robots know; {have / 2**30:.1f} GiB is available"
            )
        # the world's truth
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
        # each part's own state
        self._init_sensing(m, n)
        self._init_radio(m)
        self._init_motion(m, trace)
        self._init_ending(m)
        # planning: the tasks each robot's plan was made for, its claims, its memory
        self.planned_for = np.zeros((m, n), dtype=bool)
        # who robot i last heard had a task in its plan, and when: plans are claims, the newest
        # one known wins, and messages carry them on (RobotView.claims)
        self.claim_by = np.full((m, n), -1, dtype=np.int64)
        self.claim_t = np.full((m, n), -np.inf)
        self.memory: list[dict] = [{} for _ in range(m)]  # each robot's (RobotView.memory)
        self.heard_sig: list[tuple] = [() for _ in range(m)]
        self.replan_ms: list[float] = []
        self.frames: list[dict] | None = [] if trace else None
        self._tree, self._tree_t = None, None  # _fleet_tree's cache
        self._sent_memo: dict[int, tuple[tuple, np.ndarray]] = {}  # _sent_ids's, for a step
        # the news a policy without replans_for_done_elsewhere still replans for (decide)
        self._did = np.zeros(m, dtype=bool)  # who did a task of its own since the last decide
        self._crashes = np.zeros(m, dtype=np.int64)  # crashes each robot knew at the last one
        self._busy = np.zeros(m, dtype=bool)  # whose plan was not empty after it
        self.orders = policy.standing_orders(self.depots, self.grid.centres, n)
        self._wakes = [] if self.orders is None else sorted(self.orders.wake_times.tolist())
        self.on_step = None  # called with the time after every step (a progress bar's hook)

    def fork(self) -> World:
        """An independent copy of this world, to run on from here as ``run`` would.

        Arrays, lists (one level down: plans, tracks) and dicts are copied, the message-loss
        stream too; the scenario, the policy and the other read-only parts are shared.
        """
        other = copy.copy(self)
        for name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                value = value.copy()
            elif isinstance(value, list):
                # plans, heard and tracks hold lists, memory dicts; the rest numbers or tuples
                nested = bool(value) and isinstance(value[0], list | dict)
                value = [v.copy() for v in value] if nested else value.copy()
            elif isinstance(value, dict):
                value = dict(value)
            elif isinstance(value, np.random.Generator):
                bits = type(value.bit_generator)()
                bits.state = value.bit_generator.state
                value = np.random.Generator(bits)
            setattr(other, name, value)
        return other

    # ---------------------------------------------------------------- planning
    def _view(self, i: int, outstanding: np.ndarray, heard: list[int]) -> RobotView:
        """Robot ``i``'s view: its outstanding tasks (shape ``(N,)``, bool) and the robots it
        heard (a central policy hears every alive robot)."""
        ids = np.flatnonzero(outstanding)
        central = self.policy.central
        if central:
            heard = [int(j) for j in self._alive if j != i]
        nb = np.array(sorted(heard), dtype=np.int64)
        npos = self.pos[nb]
        links = (
            np.hypot(*(npos[:, None] - npos[None]).transpose(2, 0, 1)) <= self.config.comm_radius
        )
        np.fill_diagonal(links, False)
        silent_pos = silent_dep = np.zeros((0, 2))
        quiet = np.zeros(0, dtype=np.int64)
        if self.policy.uses_silent:
            # every robot in sight that was not heard, crashed ones included: a crashed robot
            # looks like a silent one (the ego robot cannot tell them apart)
            seen = self._fleet_tree().query_ball_point(self.pos[i], self.config.obs_radius)
            quiet = np.array(sorted(set(seen) - set(nb.tolist()) - {i}), dtype=np.int64)
            silent_pos, silent_dep = self.pos[quiet], self.depots[quiet]
        return RobotView(
            time=self.t,
            robot=i,
            position=self.pos[i].copy(),
            depot=self.depots[i],
            task_ids=ids,
            task_positions=self.tasks[ids],
            neighbour_ids=nb,
            neighbour_positions=npos,
            neighbour_depots=self.depots[nb],
            neighbour_plans=tuple(
                _ids(self.plans[s]) if central else self._sent_ids(int(s), i) for s in nb
            ),
            neighbour_links=links,
            silent_ids=quiet,
            silent_positions=silent_pos,
            silent_depots=silent_dep,
            obs_radius=self.config.obs_radius,
            comm_radius=self.config.comm_radius,
            roster=self.depots,
            num_tasks=self.config.num_tasks,
            crashed=np.flatnonzero(self.known_crashed[i]),
            claims=self.claim_by[i, ids],
            plan=_ids(self.plans[i]),
            memory=self.memory[i],
        )

    def _sent_ids(self, s: int, i: int) -> np.ndarray:
        """The plan robot ``s`` sent robot ``i`` this step, as read-only task ids.

        A sender's message holds one plan for all its receivers: converted once a step, not
        once per receiver's view (a crowd of robots that hear each other made millions of
        these at (300, 3000)). The memo keeps the plan tuple, so its ``id`` is not reused.
        """
        plan = self.sent_plans[(s, i)]
        kept = self._sent_memo.get(id(plan))
        if kept is None:
            ids = _ids(plan)
            ids.setflags(write=False)
            kept = self._sent_memo[id(plan)] = (plan, ids)
        return kept[1]

    def decide(self, alive: np.ndarray, heard: list[list[int]]) -> None:
        """Alive robots whose knowledge changed (or whose neighbours' plans did, for a policy
        that uses them, or at a standing orders' wake time) replan; ``heard`` as
        ``communicate`` returns it."""
        if self.policy.central:
            # a central planner (e.g. OR-Tools receding horizon) knows every active and done
            # task, and each robot's view holds every other alive robot as a neighbour
            self.known[alive] |= self.status != HIDDEN
            self.known_done[alive] |= self.status == DONE
            self.done_t[alive] = self.done_time
        self._sent_memo = {}
        outstanding = self.known & ~self.known_done
        changed = (outstanding != self.planned_for).any(axis=1)
        # a new task; without replans_for_done_elsewhere only that or a planned task gone
        # (checked per robot below) is news that can change a busy robot's plan
        fresh = changed
        if not self.policy.replans_for_done_elsewhere:
            fresh = (outstanding & ~self.planned_for).any(axis=1)
            # so is a task of its own just done (its route from here may change), a crash
            # learned since (the crashed robot's tasks are free), or a plan just run out (an
            # idle robot may take others' work)
            crashes = self.known_crashed.sum(axis=1)
            idle = np.fromiter(map(len, self.plans), dtype=np.int64, count=len(self.plans)) == 0
            fresh |= self._did | (crashes != self._crashes) | (idle & self._busy)
            changed |= fresh
            self._crashes = crashes
        if self._wakes and self._wakes[0] <= self.t:
            while self._wakes and self._wakes[0] <= self.t:
                self._wakes.pop(0)
            changed[:] = fresh[:] = True
        for i in alive:
            if not outstanding[i].any():
                self._idle(i)
                continue
            self._leave_home(i)
            sig = ()
            if self.policy.uses_neighbours:
                sig = tuple((s, self.sent_plans[(s, int(i))]) for s in sorted(heard[i]))
            if sig == self.heard_sig[i]:
                if not changed[i]:
                    continue
                if not fresh[i] and self.plans[i] and outstanding[i, self.plans[i]].all():
                    self.planned_for[i] = outstanding[i]  # the plan stands for this news
                    continue
            view = self._view(int(i), outstanding[i], heard[i])
            start = clock.perf_counter()
            plan = np.asarray(self.policy.plan(view), dtype=np.int64)
            self.replan_ms.append(1e3 * (clock.perf_counter() - start))
            if len(np.unique(plan)) != len(plan) or not outstanding[i, plan].all():
                raise HaloError(f"policy {self.policy.name!r} planned tasks robot {i} cannot do")
            self.plans[i] = plan.tolist()
            self.planned_for[i] = outstanding[i]
            self.claim_by[i, plan] = i
            self.claim_t[i, plan] = self.t
            self.heard_sig[i] = sig
        if not self.policy.replans_for_done_elsewhere:  # only the rule above reads these
            self._busy = np.array([len(p) > 0 for p in self.plans], dtype=bool)
            self._did[:] = False

    def _fleet_tree(self) -> cKDTree:
        """A KD-tree over every robot's position (crashed ones included), built once a step."""
        if self._tree_t != self.t:
            self._tree, self._tree_t = cKDTree(self.pos), self.t
        return self._tree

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

        Afterwards ``plans`` holds each alive robot's route for this step's motion and ``heard``
        (length ``M``) the robots whose message reached each robot; a caller may rewrite
        ``plans`` (to known outstanding tasks) before ``end_step``. ``run`` is exactly
        ``begin_step`` then ``end_step`` until the latter returns an outcome.
        """
        self.alive &= self.crash_times > self.t
        alive = np.flatnonzero(self.alive)
        self._alive = alive
        self._news_before = self.news
        self.sense(alive)
        self.heard = self.communicate(alive)
        self.decide(alive, self.heard)

    def end_step(self) -> Outcome | None:
        """Second half of a step: move, resolve arrivals, advance the clock, test the ending.

        Returns
        -------
        Outcome or None
            The mission's outcome if it ended in this step (module docstring), else ``None``.
        """
        cfg = self.config
        # after sensing, messages and replanning, before moving uses the plans up
        record_frame(self.frames, self.t, self.known, self.plans)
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
