"""The robot side of a mission: what each robot knows, decides and intends, without the truth.

``Robots`` holds, for every robot of the fleet, its ``Knowledge`` row, its plan and claims,
its policy's memory, and the messages it last heard. The world (``halo_vrp.online.world``)
hands it only observations: each robot's own position, the tasks and robots it sees, its
arrivals, and the messages the radio delivered. From those alone it replans (``decide``),
chooses where to explore or wait when its plan runs out (``explore``, ``wait_point``) and,
without the beacon, decides by the local rule when the mission is over (``going_home``).
The simulator runs one ``Robots`` for the whole fleet; a robot process runs one for its own
robots, the other rows holding what their last messages said.
"""

from __future__ import annotations

import time as clock

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.online.config import DONE, HIDDEN, SimConfig
from halo_vrp.online.contract import Policy, RobotView
from halo_vrp.online.forks import fork
from halo_vrp.online.robot.knowledge import CoverageGrid, Knowledge
from halo_vrp.online.robot.message import Message


def _ids(seq) -> np.ndarray:
    """Task ids (a list or tuple of ints) as an int64 array, shape ``(len(seq),)``.

    ``fromiter`` skips the per-element type discovery of ``np.array``: views carry every
    neighbour's plan, up to ``N`` ids each, at every replan.
    """
    return np.fromiter(seq, dtype=np.int64, count=len(seq))


class Robots:
    """The robot side of one mission of ``config`` under ``policy`` (module docstring).

    Parameters
    ----------
    config
        The mission, as robots know it: ``M``, ``N``, the hidden count, ``obs_radius``,
        ``comm_radius``, ``dt``; never the scenario's draws.
    policy
        Plans each robot's route from its ``RobotView``.
    fleet_depots
        Shape ``(M, 2)``: every robot's depot, published before the mission.
    beacon
        Whether the mission-complete beacon exists (``halo_vrp.online.world``); without it
        robots end the mission by the local rule.

    Attributes
    ----------
    knowledge
        Every robot's ``Knowledge`` row.
    pos
        Shape ``(M, 2)``: each robot's position as of this step (its own, or where its message
        said it was).
    plans
        Each robot's current plan, task ids in visiting order.
    going_home
        Shape ``(M,)``, bool: robots that decided the mission over (the local rule) and head
        home.
    heard
        Per robot, the robots whose message reached it this step.
    targets_lost
        ``(robot, task)`` pairs, appended as they happen: a robot learned that its current
        target was done (the world counts those done by another robot).
    endings_parted
        Whether some robot did what it would not have done under the other ending (went home
        by the local rule, waited at a rally point, explored elsewhere); until then the two
        endings' robots agree (``halo_vrp.online.simulator``).
    """

    def __init__(
        self, config: SimConfig, policy: Policy, fleet_depots: np.ndarray, *, beacon: bool
    ) -> None:
        m, n = config.num_robots, config.num_tasks
        self.config, self.policy, self.beacon = config, policy, beacon
        self.fleet_depots = fleet_depots
        self.grid = CoverageGrid(config.obs_radius)
        self.hidden = n - config.num_initial
        self.knowledge = Knowledge(m, n, len(self.grid))
        self.task_xy = np.full((n, 2), np.nan)  # where the tasks any robot here knows are
        self.pos = fleet_depots.copy()
        self.plans: list[list[int]] = [[] for _ in range(m)]
        self.planned_for = np.zeros((m, n), dtype=bool)  # the tasks each plan was made for
        self.memory: list[dict] = [{} for _ in range(m)]  # each robot's (RobotView.memory)
        self.heard: list[list[int]] = [[] for _ in range(m)]
        self.sent_plans: dict[tuple[int, int], tuple] = {}  # (sender, receiver) -> plan
        self.heard_sig: list[tuple] = [() for _ in range(m)]
        self.replan_ms: list[float] = []
        self.replanned: list[int] = []  # who replanned at the last decide, in replan_ms's order
        self.going_home = np.zeros(m, dtype=bool)
        self.endings_parted = False
        self.targets_lost: list[tuple[int, int]] = []
        self._sent_memo: dict[int, tuple[tuple, np.ndarray]] = {}  # _sent_ids's, for a step
        # the news a policy without replans_for_done_elsewhere still replans for (decide)
        self._did = np.zeros(m, dtype=bool)  # who did a task of its own since the last decide
        self._crashes = np.zeros(m, dtype=np.int64)  # crashes each robot knew at the last one
        self._busy = np.zeros(m, dtype=bool)  # whose plan was not empty after it
        self.orders = policy.standing_orders(fleet_depots, self.grid.centres, n)
        self._wakes = [] if self.orders is None else sorted(self.orders.wake_times.tolist())

    # robots in this process answer every step: none goes silent or comes back
    # (the robot processes' stand-in, halo_vrp.online.runtime.stand_in, has both)
    silent: frozenset[int] = frozenset()

    def rejoined(self) -> list[int]:
        return []

    def fork(self) -> Robots:
        """An independent copy (the policy shared), to run on from here twice."""
        return fork(self)

    @property
    def watches_robots(self) -> bool:
        """Whether robots need the robots they see (``see_robots``): standing orders spot
        crashes by sight, and some policies plan around robots seen but not heard."""
        return self.orders is not None or self.policy.uses_silent

    @property
    def news(self) -> int:
        """Learning events so far (``Knowledge.news``); only whether it grew is read."""
        return self.knowledge.news

    @property
    def known(self) -> np.ndarray:
        """Shape ``(M, N)``, bool: the tasks each robot knows (``Knowledge.known``)."""
        return self.knowledge.known

    # ---------------------------------------------------------------- observations
    def sense(
        self,
        t: float,
        robots: np.ndarray,
        positions: np.ndarray,
        tasks: tuple[np.ndarray, ...],
        others: tuple[np.ndarray, ...] | None,
    ) -> None:
        """Robots (shape ``(a,)``) at ``positions`` (shape ``(a, 2)``) sense at ``t``: the
        tasks in sight (``see_tasks``'s arrays), the robots in sight where they watch them
        (``see_robots``'s), and the cells around them."""
        self.move_to(robots, positions)
        self.see_tasks(*tasks, t)
        if others is not None:
            self.see_robots(*others, t)
        self.see_cells(robots, t)

    def move_to(self, robots: np.ndarray, positions: np.ndarray) -> None:
        """Robots (shape ``(a,)``) are at ``positions`` (shape ``(a, 2)``), as they sense."""
        self.pos[robots] = positions

    def see_tasks(
        self, who: np.ndarray, ids: np.ndarray, status: np.ndarray, where: np.ndarray, t: float
    ) -> None:
        """Robot ``who[s]`` sees task ``ids[s]`` at ``where[s]``, ``ACTIVE`` or ``DONE``
        (``status[s]``), at ``t`` (``Knowledge.see_tasks``)."""
        self.task_xy[ids] = where
        lost = self._targets()
        self.knowledge.see_tasks(who, ids, status, t)
        self._note_lost(lost)

    def see_robots(self, who: np.ndarray, js: np.ndarray, positions: np.ndarray, t: float) -> None:
        """Robot ``who[s]`` sees robot ``js[s]`` at ``positions[s]`` at ``t``."""
        resting = [self.fleet_depots[js]]
        if not self.beacon and self.orders is not None and self.orders.rally is not None:
            resting.append(self.orders.rally)  # robots wait there too
        self.knowledge.see_robots(
            who, js, positions, t, self.config.dt, resting, spot_crashes=self.orders is not None
        )

    def see_cells(self, robots: np.ndarray, t: float) -> None:
        """Robots (shape ``(a,)``) see the cells around their positions."""
        self.knowledge.see_cells(robots, self.grid.in_view(self.pos[robots]), t)

    def exchange(self, t: float, src: np.ndarray, dst: np.ndarray) -> None:
        """Message ``e`` from robot ``src[e]`` reached robot ``dst[e]`` (shape ``(E,)`` each):
        what the sender knew before the exchange, and its current plan."""
        self.heard = [[] for _ in self.plans]
        if len(src) == 0:
            return
        plans = {s: tuple(self.plans[s]) for s in np.unique(src).tolist()}
        for s, d in zip(src.tolist(), dst.tolist(), strict=True):
            self.heard[d].append(s)
            self.sent_plans[(s, d)] = plans[s]
        lost = self._targets()
        self.knowledge.merge(src, dst, t, self.pos, self.config.comm_radius)
        self._note_lost(lost)

    def message(self, i: int) -> Message:
        """Robot ``i``'s message this step (sent after sensing, before the exchange)."""
        rows = self.knowledge.message(i)
        known = np.flatnonzero(rows[0])
        return Message(i, self.pos[i].copy(), _ids(self.plans[i]), rows, self.task_xy[known])

    def hear(self, d: int, t: float, messages: list[Message]) -> None:
        """Robot ``d`` merges this step's ``messages``, one by one, as they came: what
        ``exchange`` does for them in one batch."""
        self.heard[d] = []
        lost = self._targets([d])
        for b in messages:
            s = b.sender
            self.heard[d].append(s)
            self.sent_plans[(s, d)] = tuple(b.plan.tolist())
            self.pos[s] = b.position
            self.task_xy[np.flatnonzero(b.rows[0])] = b.known_xy
            self.knowledge.merge_message(b.rows, d, t)
        self._note_lost(lost)

    def reached(self, i: int, tasks: list[int], t_done: list[float]) -> None:
        """Robot ``i`` reached ``tasks`` at ``t_done``: done, by it or by another robot before
        it; they leave its plan."""
        for j, t in zip(tasks, t_done, strict=True):
            self.knowledge.did(i, j, t)
            self.planned_for[i, j] = False
        self._did[i] = True
        done = set(tasks)  # the head of the plan, unless the world moved it on an older one
        self.plans[i] = [j for j in self.plans[i] if j not in done]

    def tell_everything(self, robots: np.ndarray, status: np.ndarray, done_time, tasks) -> None:
        """A central planner's robots know every task's state (shape ``(N,)``), when each was
        done and where each is (``(N, 2)``)."""
        kn = self.knowledge
        kn.known[robots] |= status != HIDDEN
        kn.known_done[robots] |= status == DONE
        kn.done_t[robots] = done_time
        self.task_xy[status != HIDDEN] = tasks[status != HIDDEN]

    def _targets(self, robots=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The robots (default: all) with a target, their targets, and whether they knew them
        done."""
        plans = self.plans if robots is None else [self.plans[i] for i in robots]
        head = np.array([p[0] if p else -1 for p in plans], dtype=np.int64)
        mine = np.flatnonzero(head >= 0)
        head = head[mine]
        if robots is not None:
            mine = np.asarray(robots, dtype=np.int64)[mine]
        return mine, head, self.knowledge.known_done[mine, head]

    def _note_lost(self, before: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        mine, head, knew = before
        lost = self.knowledge.known_done[mine, head] & ~knew
        self.targets_lost.extend(zip(mine[lost].tolist(), head[lost].tolist(), strict=True))

    # ---------------------------------------------------------------- planning
    def decide(self, alive: np.ndarray, t: float) -> None:
        """Alive robots whose knowledge changed (or whose neighbours' plans did, for a policy
        that uses them, or at a standing orders' wake time) replan."""
        kn = self.knowledge
        self._sent_memo = {}
        self.replanned = []
        outstanding = kn.known & ~kn.known_done
        changed = (outstanding != self.planned_for).any(axis=1)
        # a new task; without replans_for_done_elsewhere only that or a planned task gone
        # (checked per robot below) is news that can change a busy robot's plan
        fresh = changed
        if not self.policy.replans_for_done_elsewhere:
            fresh = (outstanding & ~self.planned_for).any(axis=1)
            # so is a task of its own just done (its route from here may change), a crash
            # learned since (the crashed robot's tasks are free), or a plan just run out (an
            # idle robot may take others' work)
            crashes = kn.known_crashed.sum(axis=1)
            idle = np.fromiter(map(len, self.plans), dtype=np.int64, count=len(self.plans)) == 0
            fresh |= self._did | (crashes != self._crashes) | (idle & self._busy)
            changed |= fresh
            self._crashes = crashes
        if self._wakes and self._wakes[0] <= t:
            while self._wakes and self._wakes[0] <= t:
                self._wakes.pop(0)
            changed[:] = fresh[:] = True
        for i in alive:
            if not outstanding[i].any():
                self._idle(i, t)
                continue
            self.going_home[i] = False
            sig = ()
            if self.policy.uses_neighbours:
                sig = tuple((s, self.sent_plans[(s, int(i))]) for s in sorted(self.heard[i]))
            if sig == self.heard_sig[i]:
                if not changed[i]:
                    continue
                if not fresh[i] and self.plans[i] and outstanding[i, self.plans[i]].all():
                    self.planned_for[i] = outstanding[i]  # the plan stands for this news
                    continue
            view = self._view(int(i), outstanding[i], t, alive)
            start = clock.perf_counter()
            plan = np.asarray(self.policy.plan(view), dtype=np.int64)
            self.replan_ms.append(1e3 * (clock.perf_counter() - start))
            self.replanned.append(int(i))
            if len(np.unique(plan)) != len(plan) or not outstanding[i, plan].all():
                raise HaloError(f"policy {self.policy.name!r} planned tasks robot {i} cannot do")
            self.plans[i] = plan.tolist()
            self.planned_for[i] = outstanding[i]
            kn.claim_by[i, plan] = i
            kn.claim_t[i, plan] = t
            self.heard_sig[i] = sig
        if not self.policy.replans_for_done_elsewhere:  # only the rule above reads these
            self._busy = np.array([len(p) > 0 for p in self.plans], dtype=bool)
            self._did[:] = False

    def _view(self, i: int, outstanding: np.ndarray, t: float, alive: np.ndarray) -> RobotView:
        """Robot ``i``'s view: its outstanding tasks (shape ``(N,)``, bool) and the robots it
        heard (a central policy hears every alive robot)."""
        kn, cfg = self.knowledge, self.config
        ids = np.flatnonzero(outstanding)
        central = self.policy.central
        heard = [int(j) for j in alive if j != i] if central else self.heard[i]
        nb = np.array(sorted(heard), dtype=np.int64)
        npos = self.pos[nb]
        links = np.hypot(*(npos[:, None] - npos[None]).transpose(2, 0, 1)) <= cfg.comm_radius
        np.fill_diagonal(links, False)
        silent_pos = silent_dep = np.zeros((0, 2))
        quiet = np.zeros(0, dtype=np.int64)
        if self.policy.uses_silent:
            # every robot in sight that was not heard, crashed ones included: a crashed robot
            # looks like a silent one (the ego robot cannot tell them apart)
            seen = np.flatnonzero(kn.last_seen[i] == t)
            quiet = np.setdiff1d(seen, nb)
            silent_pos, silent_dep = kn.seen_pos[i, quiet], self.fleet_depots[quiet]
        return RobotView(
            time=t,
            robot=i,
            position=self.pos[i].copy(),
            depot=self.fleet_depots[i],
            task_ids=ids,
            task_positions=self.task_xy[ids],
            neighbour_ids=nb,
            neighbour_positions=npos,
            neighbour_depots=self.fleet_depots[nb],
            neighbour_plans=tuple(
                _ids(self.plans[s]) if central else self._sent_ids(int(s), i) for s in nb
            ),
            neighbour_links=links,
            silent_ids=quiet,
            silent_positions=silent_pos,
            silent_depots=silent_dep,
            obs_radius=cfg.obs_radius,
            comm_radius=cfg.comm_radius,
            fleet_depots=self.fleet_depots,
            num_tasks=cfg.num_tasks,
            crashed=np.flatnonzero(kn.known_crashed[i]),
            claims=kn.claim_by[i, ids],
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

    # ---------------------------------------------------------------- nothing to do
    def _idle(self, i: int, t: float) -> None:
        """Robot ``i`` knows no outstanding task: it drops its plan, and by the local rule goes
        home when it knows the mission over; else it explores (a finished sweep restarts)."""
        kn = self.knowledge
        self.plans[i] = []
        self.planned_for[i] = False
        swept = bool((kn.coverage[i] >= kn.sweep_start[i]).all())
        if not self.beacon and (
            kn.known_done[i].sum() == self.config.num_tasks
            or (kn.coverage[i] >= self.proof_start(i)).all()
        ):
            self.going_home[i] = True
            self.endings_parted = True
        else:
            self.going_home[i] = False
            if swept:
                kn.sweep_start[i] = t

    def proof_start(self, i: int) -> float:
        """Since when robot ``i``'s coverage must show no task for it to know none is left
        (``Knowledge.proof_start``)."""
        return self.knowledge.proof_start(i, self.hidden)

    def wait_point(self, i: int) -> np.ndarray:
        """Where robot ``i`` waits with nothing of its own to explore before it may roam."""
        rally = None if self.orders is None else self.orders.rally
        if self.beacon or rally is None:
            return self.fleet_depots[i]
        self.endings_parted = True  # the beacon world's robot waits at its depot
        return rally

    def explore(self, i: int, t: float) -> np.ndarray | None:
        """Cells robot ``i`` explores toward, shape ``(C,)`` bool; ``None``: wait
        (``wait_point``).

        Those not seen since its sweep began, else those not in view now (it keeps patrolling).
        With standing orders, its own cells first; before it may roam only its own unseen ones,
        and none left means waiting. Without the beacon, under standing orders with a rally
        point, "unseen" means not seen since the local rule's proof start (``proof_start``):
        the robot explores what it needs to know the mission over, and the endings part where
        that differs from what the beacon world's robot explores.
        """
        cov, start = self.knowledge.coverage[i], self.knowledge.sweep_start[i]
        if self.beacon or self.orders is None or self.orders.rally is None:
            return self._explore(i, t, cov < start)
        local = self._explore(i, t, cov < self.proof_start(i))
        if not self.endings_parted:  # what the beacon world's robot explores, until they part
            todo = self._explore(i, t, cov < start)
            if (todo is None) != (local is None) or (todo is not None and (todo != local).any()):
                self.endings_parted = True
        return local

    def _explore(self, i: int, t: float, fresh: np.ndarray) -> np.ndarray | None:
        """``explore`` with ``fresh`` (shape ``(C,)``) the cells not yet seen."""
        cov = self.knowledge.coverage[i]
        if self.orders is not None:
            # a crashed robot's cells are everyone's to explore
            crashed = self.knowledge.known_crashed[i]
            own = self.orders.cells[i] | self.orders.cells[crashed].any(axis=0)
            if t < self.orders.roam_after[i]:
                return fresh & own if (fresh & own).any() else None
            for todo in (fresh, cov < t):
                if (todo & own).any():
                    return todo & own
                if todo.any():
                    return todo
        return fresh if fresh.any() else cov < t
