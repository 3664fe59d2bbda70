"""HALO online: each robot allocates what it knows on board, with no central planner.

``halo``: before the mission every robot computes the same roster prior
(``halo_vrp.online.policies.prior``), a split of the square among the whole fleet from the published
depots. A task's *holder* is the robot whose plan last held it, as far as the ego robot knows
(plans are versions ordered by time and robot id; they travel in messages and are passed on,
``RobotView.claims``), else its owner in the prior: a handover sticks after the robots part.

A robot that knows alike with others (its radio neighbours, who just told each other all they
knew; or, where every robot sees the whole square, every robot it sees) plans jointly with them:
the group's tasks are shared out by the central reference's polish, run by every member on the
same inputs (``halo_vrp.online.policies.joint``), and each member executes its own route.
While the group stays together and nothing new joins its pool, the joint plan stands.

Alone, a robot routes the tasks it holds (position -> share -> depot), plus others' tasks that
lie on its way (cheapest insertion under ``on_the_way``). It explores only its own part and
waits at its depot with nothing to do (without the beacon, at the centre of the square, where
waiting robots meet and pool what they saw). It takes other robots' tasks in three cases: from
the realised load, a task in sight from the end of a holder's route (over the tasks it knows
that holder holds) that is longer than its own plus the detour by ``help_margin`` task
spacings (``HaloOnline._help``); with its own share empty, the tasks of a holder that is
overdue (``patience`` times the owner's expected route length has passed) or believed crashed;
and, with nothing else it may take, the tasks within ``idle_reach`` mean task spacings of it.
It explores the others' parts only after ``patience`` times the longest expected route (a
crashed robot's part at once). That is how the tasks of a
crashed robot, or of an owner that never learns of them, get done. ``roster`` is the same with
the sweep-built prior, so the network's part stays visible.

``halo-local``: the ego robot builds its local subgraph from itself and the radio neighbours it
hears, runs the ``online`` weights and routes its own share. A robot seen within ``r`` but not
heard (a silent node) gets no share through the network (their views differ, so shares would
get lost or doubled); instead the ego robot leaves a task to a silent robot that is nearer to
it and sees it, a symmetric rule both reach without a message. With no robot node but the ego
one the allocation is "all mine" (own-route), and a robot whose share is empty takes every
known outstanding task, so no task stalls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.instance import route_length
from halo_vrp.kernels import kernel
from halo_vrp.online.contract import Policy, RobotView, StandingOrders
from halo_vrp.online.policies.joint import joint_routes, sees_square
from halo_vrp.online.policies.prior import roster_prior
from halo_vrp.routing import NumbaRouter, Router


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


@kernel()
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
        Construction of the roster prior (``"halo"``: the shipped network, the policy
        ``halo``; ``"sweep"``: the policy ``roster``; a model file: that network), or ``None``
        for the local-subgraph network (``halo-local``).
    weights
        ``halo-local``'s network: shipped weights by name (``"online"``, ``"default"``,
        ``"paper"``) or a checkpoint path.
    patience
        With a prior: an owner is overdue after ``patience`` times its expected route length,
        and a robot explores beyond its own part after ``patience`` times the longest one.
        Help from the realised load (``help_margin``) and crash reports cover what waiting
        covered before: at (100, 1000), 5 seeds, 4 gave a makespan of 0.470 against 0.627
        at 1.3 (oracle 0.382), robots no longer scattering to explore.
    on_the_way
        With a prior: the robot also takes tasks held by others whose cheapest insertion into
        its route costs less than this many mean task spacings ``1 / sqrt(N)`` (they lie on
        its way); 0 turns it off.
    idle_reach
        With a prior: a robot with nothing it may take (its own share empty, no holder overdue)
        takes the known tasks closer to it than this many mean task spacings ``1 / sqrt(N)``;
        0 turns it off.
    joint_per_task, joint_max
        With a prior: polish iterations of a joint plan, ``joint_per_task`` per task of the
        group's pool, at least 20 and at most ``joint_max`` (at (10, 100) with ``tau`` 0.5, 4
        per task kept the completion time of 200 iterations at half the polish time).
    help_margin
        With a prior: planning alone, a robot takes a task in sight from a holder whose route
        is longer than its own plus the detour by more than this many mean task spacings
        (``_help``); 0 turns it off.
    router
        Routes the ego robot's share when it plans alone; the numba router without kicks by
        default (replans are frequent and small).
    """

    prior: str | None = "halo"
    weights: str = "online"
    patience: float = 4.0
    on_the_way: float = 0.5
    idle_reach: float = 1.0
    joint_per_task: float = 4.0
    joint_max: int = 200
    help_margin: float = 5.0
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    _joint_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    # routes of others' loads that ``_help`` priced this step, keyed by holder, its place and
    # its task ids: robots near one holder price the same load (``_help``)
    _load_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    # the roster prior of the last roster seen, under the key "prior" (``_roster_prior``)
    _prior_kept: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.prior is not None and self.prior not in PRIORS and not Path(self.prior).is_file():
            known = ", ".join(PRIORS)
            raise HaloError(f"unknown roster prior {self.prior!r}; choose {known} or a model file")
        if not self.patience > 0:
            raise HaloError(f"patience must be positive, got {self.patience}")
        if self.help_margin < 0:
            raise HaloError(f"help_margin must be non-negative, got {self.help_margin}")
        if self.joint_per_task < 0 or self.joint_max < 0:
            raise HaloError("joint polish iterations must be non-negative")

    @property
    def name(self) -> str:
        if self.prior is None:
            return "halo-local"
        return {"halo": "halo", "sweep": "roster"}.get(self.prior, f"halo(prior={self.prior})")

    @property
    def uses_neighbours(self) -> bool:
        return True

    @property
    def uses_silent(self) -> bool:
        return True

    @property
    def replans_for_done_elsewhere(self) -> bool:
        # with a prior, a task done outside the robot's plan changes none of what it holds, and
        # the members of a joint plan all keep theirs: at (100, 1000) 99 % of those replans
        # gave the plan kept, and they were half of all
        return self.prior is None

    @property
    def stateless(self) -> bool:
        # the caches (weights, priors, joint plans) are keyed by their inputs; another router
        # may keep state
        return type(self.router) is NumbaRouter

    def warm_up(self) -> None:
        """Load and trace the weights and compile the router and the polish before any replan
        is timed."""
        if self.prior is None:
            from halo_vrp.allocator import (
                traced,  # torch: only a policy that runs the network needs it
            )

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
        from halo_vrp.online.policies.network import group_split

        return group_split(self.weights, starts, ends, view.task_positions)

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

    def holders(self, view: RobotView) -> np.ndarray:
        """Each known task's holder, shape ``(k,)``: its claim, else its owner in the prior."""
        holder = self._roster_prior(view).owners(view.task_positions)
        if view.claims is None:
            return holder
        return np.where(view.claims >= 0, view.claims, holder)

    def _roster_prior(self, view: RobotView):
        """``roster_prior`` of the view's roster, kept while the roster array is the same
        object (it is, within a run): hashing the depots at every call was a visible share of
        a large run."""
        kept = self._prior_kept.get("prior")
        if kept is None or kept[0] is not view.roster or kept[1] != view.num_tasks:
            kept = (view.roster, view.num_tasks,
                    roster_prior(view.roster, view.num_tasks, self.prior))  # fmt: skip
            self._prior_kept["prior"] = kept
        return kept[2]

    def share(self, view: RobotView, holder: np.ndarray | None = None) -> np.ndarray:
        """Indices into ``view.task_ids`` the ego robot takes alone, shape ``(j,)``, ascending;
        ``holder``: ``holders(view)`` where the caller has it.

        With a prior: the tasks it holds, else those whose holder is overdue or crashed.
        ``halo-local``: the network's share of its local subgraph, less what a nearer silent
        robot sees.
        """
        if self.prior is not None:
            prior = self._roster_prior(view)
            holder = self.holders(view) if holder is None else holder
            own = holder == view.robot
            if own.any():
                return np.flatnonzero(own)
            crashed = _member(holder, view.crashed, len(view.roster))
            return np.flatnonzero((self.patience * prior.lengths[holder] <= view.time) | crashed)
        mine = self.network_share(view)
        if len(view.silent_positions) == 0 or len(mine) == 0:
            return mine
        pts = view.task_positions[mine]  # (j, 2)
        own = np.hypot(*(pts - view.position).T)  # (j,)
        other = np.hypot(*(pts[:, None] - view.silent_positions[None]).transpose(2, 0, 1))
        defer = ((other < own[:, None]) & (other < view.obs_radius)).any(axis=1)
        return mine[~defer]

    def consensus_group(self, view: RobotView) -> tuple[np.ndarray, np.ndarray]:
        """The robots that know alike with the ego robot, itself included (ids ascending, no
        robot believed crashed), and their positions, shapes ``(g,)`` and ``(g, 2)``: the radio
        neighbours it heard, and, if it sees the whole square, every robot it sees that does
        too."""
        ids = [view.robot, *view.neighbour_ids.tolist()]
        pos = [view.position, *view.neighbour_positions]
        if sees_square(view.position, view.obs_radius):
            for j, p in zip(view.silent_ids.tolist(), view.silent_positions, strict=True):
                if sees_square(p, view.obs_radius):
                    ids.append(j)
                    pos.append(p)
        ids = np.asarray(ids, dtype=np.int64)
        keep = ~_member(ids, view.crashed, len(view.roster)) if len(view.roster) else ids >= 0
        order = np.argsort(ids[keep], kind="stable")
        return ids[keep][order], np.asarray(pos, dtype=np.float64).reshape(-1, 2)[keep][order]

    def joint_plan(
        self,
        view: RobotView,
        group: np.ndarray,
        positions: np.ndarray,
        holder: np.ndarray | None = None,
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The consensus group's pool (indices into the view's tasks its members hold,
        ascending; a crashed robot's tasks are left to members whose own work is done, as alone)
        and its joint routes (``g`` arrays of indices into the
        view's tasks, in visiting order), computed as every member computes them; ``holder``:
        ``holders(view)`` where the caller has it.

        A member's route starts from its current plan (a heard one's as it sent it, the ego
        robot's own; one only seen from the joint plan the group made at the ego robot's last
        replan). If the group planned together at that replan and every pool task is in some
        member's plan, the plans stand (minus what is done); else ``joint_routes`` shares the
        pool out again.
        """
        m = len(view.roster)
        holder = self.holders(view) if holder is None else holder
        pool = np.flatnonzero(_member(holder, group, m))
        ids = view.task_ids[pool]
        memory = view.memory if view.memory is not None else {}
        last = memory.get("joint")
        if last is not None and not np.array_equal(last[0], group):
            last = None
        sent = dict(zip(view.neighbour_ids.tolist(), view.neighbour_plans, strict=True))
        sent[view.robot] = view.plan
        seqs = []
        for s, j in enumerate(group.tolist()):
            if j in sent and (j != view.robot or len(view.plan) or last is None):
                seqs.append(tuple(np.asarray(sent[j]).tolist()))
            else:
                seqs.append(last[1][s] if last is not None else ())
        row = {int(x): k for k, x in enumerate(ids.tolist())}
        planned = {x for seq in seqs for x in seq}
        if last is not None and planned.issuperset(row):
            # nothing new to share out: every task of the pool is in some member's plan
            routes = [np.array([row[x] for x in seq if x in row], np.int64) for seq in seqs]
            return pool, [pool[r] for r in routes]
        key = (view.time, group.tobytes(), positions.tobytes(), ids.tobytes(), tuple(seqs))
        cache = self._joint_cache
        if cache.get("time") != view.time:  # every member of a group plans in the same step
            cache.clear()
            cache["time"] = view.time
        routes = cache.get(key)
        if routes is None:
            placed: set[int] = set()
            initial = [[row[x] for x in seq if x in row and not (x in placed or placed.add(x))]
                       for seq in seqs]  # fmt: skip
            iterations = int(min(self.joint_max, max(20, self.joint_per_task * len(pool))))
            routes = joint_routes(
                view.task_positions[pool], positions, view.roster[group], initial, iterations
            )
            cache[key] = routes
        return pool, [pool[r] for r in routes]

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
        holder = self.holders(view) if self.prior is not None else None
        if self.prior is not None:
            group, positions = self.consensus_group(view)
            if len(group) > 1:
                pool, routes = self.joint_plan(view, group, positions, holder)
                if view.memory is not None:
                    plans = [tuple(view.task_ids[r].tolist()) for r in routes]
                    view.memory["joint"] = (group, plans)
                mine = routes[int(np.searchsorted(group, view.robot))]
                if len(mine):
                    return view.task_ids[mine]
                # nothing for me in the group: what is free outside it
                rest = np.setdiff1d(self.share(view, holder), pool)
                rest = rest[holder[rest] != view.robot]
                return view.task_ids[self._route(view, rest)] if len(rest) else rest
            if view.memory is not None:
                view.memory.pop("joint", None)  # a joint plan stands only while planned jointly
        route = self._alone(view, holder)
        if self.prior is not None and self.help_margin > 0:
            route = self._help(view, route, holder)
        return view.task_ids[route]

    def _alone(self, view: RobotView, holder: np.ndarray | None) -> np.ndarray:
        """The route of a robot planning alone, indices into the view's tasks (class
        docstring), before it helps; ``holder``: ``holders(view)`` with a prior."""
        mine = self.share(view, holder)
        if len(mine) == 0 and self.prior is None:  # idle: help with everything it knows
            mine = np.arange(len(view.task_ids))
        if len(mine) == 0 and self.prior is not None and self.idle_reach > 0:
            # idle: the known tasks close by are cheap to do, and their holder may be far off
            spacing = 1 / math.sqrt(max(view.num_tasks, 1))
            near = np.hypot(*(view.task_positions - view.position).T) < self.idle_reach * spacing
            if near.any():  # routed without the tasks-on-the-way step below
                return self._route(view, np.flatnonzero(near))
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
        return route

    def _help(self, view: RobotView, route: np.ndarray, holder: np.ndarray) -> np.ndarray:
        """``route`` (indices into the view's tasks) with the tasks in sight it takes from
        more loaded holders, re-routed; ``holder``: ``holders(view)``.

        A holder's load is its route over the tasks the ego robot knows it holds, from where the
        ego robot sees it (else from its depot) to its depot. The ego robot takes the last task
        of that route that it sees while its own route plus the detour stays ``help_margin``
        mean task spacings shorter than what the holder has left without it. The holder, not
        knowing, may still head there; it drops the task once it sees it done.
        """
        near = np.hypot(*(view.task_positions - view.position).T) < view.obs_radius
        free = near & (holder != view.robot) & ~_member(holder, view.crashed, len(view.roster))
        free[route] = False
        if not free.any():
            return route
        where = dict(zip(view.silent_ids.tolist(), view.silent_positions, strict=True))
        where.update(zip(view.neighbour_ids.tolist(), view.neighbour_positions, strict=True))
        margin = self.help_margin / math.sqrt(max(view.num_tasks, 1))
        pts = view.task_positions
        in_route = np.zeros(len(pts), dtype=bool)
        in_route[route] = True
        path = np.concatenate([view.position[None], pts[route], view.depot[None]])
        mine = route_length(view.position, view.depot, pts[route])
        # each holder's tasks, ascending: one stable sort instead of a scan per holder
        by_holder = np.argsort(holder, kind="stable")
        bounds = np.searchsorted(holder[by_holder], np.arange(len(view.roster) + 1))
        cap = self._load_caps(view, holder, where, in_route) if self.stateless else None
        cheapest = np.full(len(pts), np.inf)  # each free task's detour into my route
        cheapest[free] = _cheapest_insertion(pts[free], path)
        for j in np.unique(holder[free]).tolist():
            theirs = by_holder[bounds[j] : bounds[j + 1]]
            theirs = theirs[~in_route[theirs]]
            start = where.get(j, view.roster[j])
            while len(theirs):
                if cap is not None and mine + cheapest[theirs].min() + margin >= cap[j]:
                    break  # no task of j can pass the test below: its load is not routed
                ordered, left = self._load(view, j, start, theirs)
                tail = ordered[free[ordered]]
                if len(tail) == 0:
                    break
                task = tail[-1]
                detour = _cheapest_insertion(pts[[task]], path)[0]
                if mine + detour + margin >= left:
                    break
                route = self._route(view, np.append(route, task))
                in_route[:] = False
                in_route[route] = True
                path = np.concatenate([view.position[None], pts[route], view.depot[None]])
                mine = route_length(view.position, view.depot, pts[route])
                free[task] = False
                theirs = theirs[theirs != task]
                cheapest[:] = np.inf  # a longer path: the cheapest insertions may fall
                cheapest[free] = _cheapest_insertion(pts[free], path)
        return route

    def _load_caps(
        self, view: RobotView, holder: np.ndarray, where: dict, in_route: np.ndarray
    ) -> np.ndarray:
        """A bound on each holder's load (``_load``'s length) without routing it, shape ``(M,)``.

        The numba router inserts each task where the path grows least, so by no more than going
        there and back from an end of the path, and its moves only shorten the path: the load is
        at most the direct leg plus those round trips. At (100, 1000) this bound settled 60 % of
        the loads ``_help`` priced, without a route.
        """
        m = len(view.roster)
        seen = view.roster.copy()  # where the ego robot puts each holder's path start
        for j, p in where.items():
            seen[j] = p
        held = np.flatnonzero((holder >= 0) & ~in_route)
        own = holder[held]
        pts = view.task_positions[held]
        trips = 2 * np.minimum(
            np.hypot(*(pts - seen[own]).T), np.hypot(*(pts - view.roster[own]).T)
        )
        legs = np.hypot(*(seen - view.roster).T)
        # a relative slack: the router's float arithmetic may round a move's gain
        return (legs + np.bincount(own, weights=trips, minlength=m)) * (1 + 1e-9)

    def _load(
        self, view: RobotView, j: int, start: np.ndarray, theirs: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Holder ``j``'s route from ``start`` over ``theirs`` (indices into the view's tasks,
        ascending) to its depot, in visiting order, and its length.

        Kept for the step when the router is the stateless numba one: robots around one holder
        price the same load, and these routes were most of a large run's time.
        """
        pts, home = view.task_positions, view.roster[j]
        key = (j, start.tobytes(), view.task_ids[theirs].tobytes())
        cache = self._load_cache
        if cache.get("time") != view.time:
            cache.clear()
            cache["time"] = view.time
        hit = cache.get(key)
        if hit is None:
            order, _ = self.router.route(
                start[None], home[None], pts[theirs][None], np.array([len(theirs)])
            )
            order = order[0, : len(theirs)]
            hit = order, route_length(start, home, pts[theirs[order]])
            if self.stateless:
                cache[key] = hit
        return theirs[hit[0]], hit[1]
