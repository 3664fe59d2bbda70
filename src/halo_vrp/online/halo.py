"""HALO online: each robot allocates what it knows on board, with no central planner.

``halo``: before the mission every robot computes the same roster prior
(:mod:`halo_vrp.online.prior`), a split of the square among the whole fleet from the published
depots. A task's *holder* is the robot whose plan last held it, as far as the ego robot knows
(plans travel in messages and are passed on, :attr:`RobotView.claims`), else its owner in the
prior: a handover sticks after the robots part. Alone, a robot routes the tasks it holds
(position -> share -> depot), plus others' tasks that lie on its way (cheapest insertion under
``on_the_way``). When it hears radio neighbours, its local subgraph is itself, those neighbours
and the tasks any of them holds; the ``online`` network splits it and the split is kept where it
shortens the group's longest known route (:meth:`HaloOnline.guarded_split`), else each keeps
what it holds. The robot remembers that split while it hears the same neighbours and their pool
gains no task, so the network runs when the group or its work changes, not at every replan.

A robot explores only its own part and waits at its depot with nothing to do (without the
beacon, at the centre of the square, where waiting robots meet and pool what they saw). It
takes another robot's task only when its own share is empty and that holder is overdue
(``patience`` times the owner's expected route length has passed) or believed crashed, or,
with nothing else it may take, when the task is within ``idle_reach`` mean task spacings of
it; it explores the others' parts only after ``patience`` times the longest expected route (a
crashed robot's part at once). That is how the tasks of a crashed robot, or of an owner that
never learns of them, get done. ``roster`` is the same with the sweep-built prior and no
radio split, so the network's part stays visible.

``halo-local``: the ego robot builds its local subgraph from itself and the radio neighbours it
hears, runs the ``online`` weights and routes its own share. A robot seen within ``r`` but not
heard (a silent node) gets no share through the network (their views differ, so shares would
get lost or doubled); instead the ego robot leaves a task to a silent robot that is nearer to
it and sees it, a symmetric rule both reach without a message. With no robot node but the ego
one the allocation is "all mine" (own-route), and a robot whose share is empty takes every
known outstanding task, so no task stalls.

Measured at (10 robots, 100 tasks, tau 0.05, r 0.3) on tuning seeds: helping overdue owners
while still busy, or patrolling one's own part instead of waiting, made the makespan worse;
the guard, sticky handovers and tasks on the way each lowered it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numba as nb
import numpy as np

from halo_vrp import traced
from halo_vrp.errors import HaloError
from halo_vrp.online.contract import Policy, RobotView, StandingOrders
from halo_vrp.online.network import group_split
from halo_vrp.online.prior import roster_prior
from halo_vrp.routing import NumbaRouter, Router, route_allocation


def _restrict(view: RobotView, rows: np.ndarray) -> RobotView:
    """``view`` with only the tasks ``rows`` (indices into ``view.task_ids``)."""
    return replace(view, task_ids=view.task_ids[rows], task_positions=view.task_positions[rows])


def _member(robots: np.ndarray, among: np.ndarray, m: int) -> np.ndarray:
    """``np.isin(robots, among)`` for robot indices below ``m`` (``-1``: none, never among).

    A lookup table: it runs at every replan over up to ``N`` tasks' holders, where ``isin``'s
    sort was a visible share of a large run.
    """
    table = np.zeros(m + 1, dtype=bool)  # entry m: index -1
    table[np.asarray(among, dtype=np.int64)] = True
    return table[robots]


@nb.njit(cache=True)
def _cheapest_insertion(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Each point's cheapest insertion cost into the polyline ``path``, shape ``(q,)``.

    ``points``: shape ``(q, 2)``; ``path``: shape ``(L + 2, 2)``. The cost of inserting ``x``
    between ``a`` and ``b`` is ``|x - a| + |x - b| - |b - a|``. Compiled: late in a large run a
    robot knows thousands of others' tasks, and the ``(q, L + 1)`` arrays numpy built for this
    at every replan were a sixth of the run.
    """
    out = np.empty(len(points))
    for j in range(len(points)):
        x, y = points[j, 0], points[j, 1]
        best = np.inf
        for e in range(len(path) - 1):
            ax, ay, bx, by = path[e, 0], path[e, 1], path[e + 1, 0], path[e + 1, 1]
            c = (
                math.hypot(x - ax, y - ay)
                + math.hypot(x - bx, y - by)
                - math.hypot(bx - ax, by - ay)
            )
            best = min(best, c)
        out[j] = best
    return out


PRIORS = ("halo", "sweep")


@dataclass(frozen=True)
class HaloOnline(Policy):
    """The HALO online policies (module docstring).

    Parameters
    ----------
    prior
        Construction of the roster prior (``"halo"``: the policy ``halo``; ``"sweep"``: the
        policy ``roster``), or ``None`` for the local-subgraph network (``halo-local``).
    weights
        The network splitting a radio group's tasks: shipped weights by name (``"online"``,
        ``"default"``, ``"paper"``) or a checkpoint path.
    patience
        With a prior: an owner is overdue after ``patience`` times its expected route length,
        and a robot explores beyond its own part after ``patience`` times the longest one.
    radio_split
        With a prior: the network splits the radio group's tasks (``halo``); ``False``: the
        prior alone decides (``roster``).
    on_the_way
        With a prior: the robot also takes tasks held by others whose cheapest insertion into
        its route costs less than this many mean task spacings ``1 / sqrt(N)`` (they lie on
        its way); 0 turns it off.
    idle_reach
        With a prior: a robot with nothing it may take (its own share empty, no holder overdue)
        takes the known tasks closer to it than this many mean task spacings ``1 / sqrt(N)``;
        0 turns it off.
    router
        Routes the ego robot's share; the numba router without kicks by default (replans are
        frequent and small).
    """

    prior: str | None = "halo"
    weights: str = "online"
    patience: float = 1.3
    radio_split: bool = True
    on_the_way: float = 0.5
    idle_reach: float = 1.0
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))

    def __post_init__(self) -> None:
        if self.prior is not None and self.prior not in PRIORS:
            raise HaloError(f"unknown roster prior {self.prior!r}; choose from {', '.join(PRIORS)}")
        if not self.patience > 0:
            raise HaloError(f"patience must be positive, got {self.patience}")

    @property
    def name(self) -> str:
        if self.prior is None:
            return "halo-local"
        if (self.prior, self.radio_split) == ("halo", True):
            return "halo"
        if (self.prior, self.radio_split) == ("sweep", False):
            return "roster"
        return f"halo(prior={self.prior}, radio_split={self.radio_split})"

    @property
    def uses_neighbours(self) -> bool:
        return self.prior is None or self.radio_split

    @property
    def uses_silent(self) -> bool:
        return self.prior is None

    @property
    def stateless(self) -> bool:
        # the caches (weights, priors) are keyed by their inputs; another router may keep state
        return type(self.router) is NumbaRouter

    def warm_up(self) -> None:
        """Load and trace the weights and compile the router before any replan is timed."""
        if self.uses_neighbours:
            traced.warm_up(self.weights)
        view = RobotView(
            time=0.0,
            robot=0,
            position=np.array([0.5, 0.5]),
            depot=np.array([0.5, 0.5]),
            task_ids=np.arange(3),
            task_positions=np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]),
            neighbour_ids=np.array([1]),
            neighbour_positions=np.array([[0.52, 0.5]]),
            neighbour_depots=np.array([[0.9, 0.9]]),
            neighbour_plans=(np.zeros(0, np.int64),),
            neighbour_links=np.zeros((1, 1), bool),
            roster=np.array([[0.5, 0.5], [0.9, 0.9]]),
            num_tasks=3,
        )
        self.plan(view)

    def network_share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the network gives the ego robot among its radio group."""
        k = len(view.task_ids)
        if len(view.neighbour_ids) == 0 or k == 0:
            return np.arange(k)
        return np.flatnonzero(self.network_split(view) == 0)

    def network_split(self, view: RobotView) -> np.ndarray:
        """The network's allocation of the view's tasks, shape ``(k,)``: 0 is the ego robot,
        ``1 + j`` its neighbour ``j``."""
        starts = np.concatenate([view.position[None], view.neighbour_positions])
        ends = np.concatenate([view.depot[None], view.neighbour_depots])
        return group_split(self.weights, starts, ends, view.task_positions)

    def guarded_split(self, view: RobotView, holder: np.ndarray) -> np.ndarray:
        """The network's split of the radio group's tasks if it shortens the group's longest
        known route, else each task to its holder; shape ``(k,)`` as :meth:`network_split`.

        ``holder``: shape ``(k,)``, each task's holder (see :meth:`share`). Tasks held outside
        the group keep the network's choice in both. Every member computes the same from the
        same knowledge, so the choice needs no extra message.
        """
        net = self.network_split(view)
        group = np.concatenate([[view.robot], view.neighbour_ids])
        member = group[None] == holder[:, None]  # (k, g)
        kept = np.where(member.any(1), member.argmax(1), net)
        starts = np.concatenate([view.position[None], view.neighbour_positions])
        ends = np.concatenate([view.depot[None], view.neighbour_depots])
        lengths, _ = route_allocation(
            self.router,
            np.broadcast_to(view.task_positions, (2, *view.task_positions.shape)),
            np.stack([net, kept]),
            np.broadcast_to(starts, (2, *starts.shape)),
            np.broadcast_to(ends, (2, *ends.shape)),
        )
        return net if lengths[0].max() < lengths[1].max() - 1e-9 else kept

    def _group_split(
        self, view: RobotView, group: np.ndarray, pool: np.ndarray, holder: np.ndarray
    ) -> np.ndarray:
        """The robot each task of ``pool`` (indices into the view's tasks) goes to in the radio
        group ``group`` (robot ids, the ego robot first), shape ``(p,)``.

        The split is decided when the group or its pool changes and remembered (``view.memory``)
        while the same group stays together and its pool only loses tasks (done ones): the robots
        have moved since, but the split they agreed on stands, as a handover sticks. Measured at
        (100 robots, 1000 tasks), about half the network calls of a run came with the group and pool
        of the robot's previous one.
        """
        ids = view.task_ids[pool]
        memory = view.memory
        if memory is not None:
            past = memory.get("split")
            if past is not None and np.array_equal(past[0], group):
                at = np.searchsorted(past[1], ids).clip(max=len(past[1]) - 1)
                if (past[1][at] == ids).all():
                    return past[2][at]
        local = _restrict(view, pool)
        to = group[self.guarded_split(local, holder)]
        if memory is not None:
            memory["split"] = (group, ids, to)  # ids ascending: view.task_ids are
        return to

    def standing_orders(
        self, roster: np.ndarray, centres: np.ndarray, num_tasks: int
    ) -> StandingOrders | None:
        """With a prior: each robot's own cells, when it may roam, and the overdue times."""
        if self.prior is None:
            return None
        prior = roster_prior(roster, num_tasks, self.prior)
        cells = prior.owners(centres)[None] == np.arange(len(roster))[:, None]
        due = self.patience * prior.lengths
        # without the beacon, robots with nothing to do wait together here (module docstring)
        rally = np.array([0.5, 0.5])
        return StandingOrders(cells, np.full(len(roster), due.max()), np.unique(due), rally)

    def share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the ego robot takes, shape ``(j,)``, ascending."""
        if self.prior is not None:
            prior = roster_prior(view.roster, view.num_tasks, self.prior)
            # a task's holder: the robot whose plan last held it (a handover sticks), else its
            # owner in the prior
            holder = prior.owners(view.task_positions)
            if view.claims is not None:
                holder = np.where(view.claims >= 0, view.claims, holder)
            own = holder == view.robot
            crashed = _member(holder, view.crashed, len(view.roster))
            free = (self.patience * prior.lengths[holder] <= view.time) | crashed
            if self.radio_split and len(view.neighbour_ids):
                # the local subgraph: the ego robot, the neighbours it hears, and the tasks any of
                # them holds (or a crashed robot held); the network splits it. Overdue outsiders'
                # tasks stay out: late in a mission every owner is overdue, and pooling them all
                # pulls the group across the square.
                group = np.concatenate([[view.robot], view.neighbour_ids])
                in_group = _member(holder, group, len(view.roster))
                pool = np.flatnonzero(in_group | crashed)
                mine = pool[:0]
                if len(pool):
                    mine = pool[self._group_split(view, group, pool, holder[pool]) == view.robot]
                return mine if len(mine) else np.flatnonzero(free & ~in_group)
            return np.flatnonzero(own) if own.any() else np.flatnonzero(free)
        mine = self.network_share(view)
        if len(view.silent_positions) == 0 or len(mine) == 0:
            return mine
        pts = view.task_positions[mine]  # (j, 2)
        own = np.hypot(*(pts - view.position).T)  # (j,)
        other = np.hypot(*(pts[:, None] - view.silent_positions[None]).transpose(2, 0, 1))
        defer = ((other < own[:, None]) & (other < view.obs_radius)).any(axis=1)
        return mine[~defer]

    def _route(self, view: RobotView, mine: np.ndarray) -> np.ndarray:
        """``mine`` (indices into the view's tasks) in the router's visiting order."""
        order, _ = self.router.route(
            view.position[None],
            view.depot[None],
            view.task_positions[mine][None],
            np.array([len(mine)]),
        )
        return mine[order[0, : len(mine)]]

    def plan(self, view: RobotView) -> np.ndarray:
        mine = self.share(view)
        if len(mine) == 0 and self.prior is None:  # idle: help with everything it knows
            mine = np.arange(len(view.task_ids))
        if len(mine) == 0 and self.prior is not None and self.idle_reach > 0:
            # idle: the known tasks close by are cheap to do, and their holder may be far off
            spacing = 1 / math.sqrt(max(view.num_tasks, 1))
            near = np.hypot(*(view.task_positions - view.position).T) < self.idle_reach * spacing
            if near.any():  # routed without the tasks-on-the-way step below
                return view.task_ids[self._route(view, np.flatnonzero(near))]
        if len(mine) == 0:
            return np.zeros(0, dtype=np.int64)
        route = self._route(view, mine)
        if self.prior is not None and self.on_the_way > 0 and len(mine) < len(view.task_ids):
            # others' tasks that lie on the way: cheapest insertion into the route
            path = np.concatenate(
                [view.position[None], view.task_positions[route], view.depot[None]]
            )
            taken = np.zeros(len(view.task_ids), dtype=bool)
            taken[mine] = True
            rest = np.flatnonzero(~taken)
            cost = _cheapest_insertion(view.task_positions[rest], path)
            # in units of the mean task spacing, so the rule scales with the task count
            extra = rest[cost < self.on_the_way / math.sqrt(max(view.num_tasks, 1))]
            if len(extra):
                route = self._route(view, np.concatenate([mine, extra]))
        return view.task_ids[route]
