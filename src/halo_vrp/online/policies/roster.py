"""``roster``, the default online policy, and ``halo``: the roster prior, joint plans among
robots that know alike, and help from the realised load, all on board.

Before the mission every robot computes the same roster prior
(``halo_vrp.online.policies.prior``), a split of the square among the whole fleet from the
published depots: by the sweep (``roster``) or by the network (``halo``). A task's *holder* is
the robot whose plan last held it, as far as the ego robot knows (plans are versions ordered by
time and robot id; they travel in messages and are passed on, ``RobotView.claims``), else its
owner in the prior: a handover sticks after the robots part.

A robot that knows alike with others (its radio neighbours, who just told each other all they
knew; or, where every robot sees the whole square, every robot it sees) plans jointly with them:
the group's tasks are shared out by the central reference's polish, run by every member on the
same inputs (``halo_vrp.online.policies.joint``), and each member executes its own route.
While the group stays together and nothing new joins its pool, the joint plan stands.

Alone, a robot routes the tasks it holds (position -> share -> depot), plus others' tasks that
lie on its way. It explores only its own part and waits at its depot with nothing to do
(without the beacon, at the centre of the square, where waiting robots meet and pool what they
saw). It takes other robots' tasks in three cases: from the realised load
(``halo_vrp.online.policies.helping``); with its own share empty, the tasks of a holder that is
overdue or believed crashed; and, with nothing else it may take, the tasks close by. It explores
the others' parts only after ``patience`` times the longest expected route (a crashed robot's
part at once). That is how the tasks of a crashed robot, or of an owner that never learns of
them, get done.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.online.contract import Policy, RobotView, StandingOrders
from halo_vrp.online.policies.geometry import cheapest_insertion, member, route_on
from halo_vrp.online.policies.helping import Loads
from halo_vrp.online.policies.joint import joint_routes, sees_square
from halo_vrp.online.policies.prior import roster_prior
from halo_vrp.routing import NumbaRouter, Router

PRIORS = ("sweep", "halo")  # the roster prior's constructions: the sweep's, the network's


@dataclass(frozen=True)
class Roster(Policy):
    """The roster policies (module docstring): ``Roster()`` is ``roster``,
    ``Roster(prior="halo")`` is ``halo``.

    Parameters
    ----------
    prior
        Construction of the roster prior: ``"sweep"``, ``"halo"`` (the shipped network) or a
        model file (that network).
    patience
        An owner is overdue after ``patience`` times its expected route length, and a robot
        explores beyond its own part after ``patience`` times the longest one: long enough
        that robots do not scatter to explore work their owners are doing (docs/design.md,
        "Patience").
    on_the_way
        The robot also takes tasks held by others whose cheapest insertion into its route costs
        less than this many mean task spacings ``1 / sqrt(N)`` (they lie on its way); 0 turns it
        off.
    idle_reach
        A robot with nothing it may take (its own share empty, no holder overdue) takes the
        known tasks closer to it than this many mean task spacings; 0 turns it off.
    joint_per_task, joint_max
        Polish iterations of a joint plan, ``joint_per_task`` per task of the group's pool, at
        least 20 and at most ``joint_max`` (docs/design.md, "Handovers stick").
    help_margin
        Planning alone, a robot takes a task in sight from a holder whose route is longer than
        its own plus the detour by more than this many mean task spacings; 0 turns it off.
    router
        Routes the ego robot's share when it plans alone; the numba router without kicks by
        default (replans are frequent and small).
    """

    prior: str = "sweep"
    patience: float = 4.0
    on_the_way: float = 0.5
    idle_reach: float = 1.0
    joint_per_task: float = 4.0
    joint_max: int = 200
    help_margin: float = 5.0
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    uses_neighbours = True
    uses_silent = True
    # a task done outside the robot's plan changes none of what it holds, and the members of
    # a joint plan all keep theirs: at (100, 1000) 99 % of those replans gave the plan kept
    replans_for_done_elsewhere = False
    _joint_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    # the roster prior of the last roster seen, under the key "prior" (``_roster_prior``)
    _prior_kept: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _loads: Loads = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.prior not in PRIORS and not Path(self.prior).is_file():
            known = ", ".join(PRIORS)
            raise HaloError(f"unknown roster prior {self.prior!r}; choose {known} or a model file")
        if not self.patience > 0:
            raise HaloError(f"patience must be positive, got {self.patience}")
        if self.help_margin < 0:
            raise HaloError(f"help_margin must be non-negative, got {self.help_margin}")
        if self.joint_per_task < 0 or self.joint_max < 0:
            raise HaloError("joint polish iterations must be non-negative")
        object.__setattr__(self, "_loads", Loads(self.router, keep=self.stateless))

    @property
    def name(self) -> str:
        return {"halo": "halo", "sweep": "roster"}.get(self.prior, f"halo(prior={self.prior})")

    @property
    def stateless(self) -> bool:
        # the caches (priors, joint plans, loads) are keyed by their inputs; another router
        # may keep state
        return type(self.router) is NumbaRouter

    def warm_up(self) -> None:
        """Compile the router and the polish before any replan is timed."""
        self.plan(toy_view())

    def standing_orders(
        self, fleet_depots: np.ndarray, centres: np.ndarray, num_tasks: int
    ) -> StandingOrders | None:
        """Each robot's own cells, when it may roam, and the overdue times."""
        prior = roster_prior(fleet_depots, num_tasks, self.prior)
        cells = prior.owners(centres)[None] == np.arange(len(fleet_depots))[:, None]
        due = self.patience * prior.lengths
        # without the beacon, robots with nothing to do wait together here (module docstring)
        rally = np.array([0.5, 0.5])
        return StandingOrders(cells, np.full(len(fleet_depots), due.max()), np.unique(due), rally)

    def holders(self, view: RobotView) -> np.ndarray:
        """Each known task's holder, shape ``(k,)``: its claim, else its owner in the prior."""
        holder = self._roster_prior(view).owners(view.task_positions)
        if view.claims is None:
            return holder
        return np.where(view.claims >= 0, view.claims, holder)

    def _roster_prior(self, view: RobotView):
        """``roster_prior`` of the view's fleet depots, kept while that array is the same
        object (it is, within a run): hashing the depots at every call was a visible share of
        a large run."""
        kept = self._prior_kept.get("prior")
        if kept is None or kept[0] is not view.fleet_depots or kept[1] != view.num_tasks:
            kept = (view.fleet_depots, view.num_tasks,
                    roster_prior(view.fleet_depots, view.num_tasks, self.prior))  # fmt: skip
            self._prior_kept["prior"] = kept
        return kept[2]

    def share(self, view: RobotView, holder: np.ndarray | None = None) -> np.ndarray:
        """Indices into ``view.task_ids`` the ego robot takes alone, shape ``(j,)``, ascending:
        the tasks it holds, else those whose holder is overdue or crashed; ``holder``:
        ``holders(view)`` where the caller has it."""
        prior = self._roster_prior(view)
        holder = self.holders(view) if holder is None else holder
        own = holder == view.robot
        if own.any():
            return np.flatnonzero(own)
        crashed = member(holder, view.crashed, len(view.fleet_depots))
        return np.flatnonzero((self.patience * prior.lengths[holder] <= view.time) | crashed)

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
        keep = (
            ~member(ids, view.crashed, len(view.fleet_depots))
            if len(view.fleet_depots)
            else ids >= 0
        )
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
        m = len(view.fleet_depots)
        holder = self.holders(view) if holder is None else holder
        pool = np.flatnonzero(member(holder, group, m))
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
                view.task_positions[pool], positions, view.fleet_depots[group], initial, iterations
            )
            cache[key] = routes
        return pool, [pool[r] for r in routes]

    def plan(self, view: RobotView) -> np.ndarray:
        holder = self.holders(view)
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
            return view.task_ids[route_on(self.router, view, rest)] if len(rest) else rest
        if view.memory is not None:
            view.memory.pop("joint", None)  # a joint plan stands only while planned jointly
        route = self._alone(view, holder)
        if self.help_margin > 0:
            route = self._loads.help(view, route, holder, self.help_margin)
        return view.task_ids[route]

    def _alone(self, view: RobotView, holder: np.ndarray) -> np.ndarray:
        """The route of a robot planning alone, indices into the view's tasks (module
        docstring), before it helps."""
        mine = self.share(view, holder)
        if len(mine) == 0 and self.idle_reach > 0:
            # idle: the known tasks close by are cheap to do, and their holder may be far off
            spacing = 1 / math.sqrt(max(view.num_tasks, 1))
            near = np.hypot(*(view.task_positions - view.position).T) < self.idle_reach * spacing
            if near.any():  # routed without the tasks-on-the-way step below
                return route_on(self.router, view, np.flatnonzero(near))
        if len(mine) == 0:
            return np.zeros(0, dtype=np.int64)
        route = route_on(self.router, view, mine)
        if self.on_the_way > 0 and len(mine) < len(view.task_ids):
            # others' tasks that lie on the way: cheapest insertion into the route
            path = np.concatenate(
                [view.position[None], view.task_positions[route], view.depot[None]]
            )
            taken = np.zeros(len(view.task_ids), dtype=bool)
            taken[mine] = True
            rest = np.flatnonzero(~taken)
            cost = cheapest_insertion(view.task_positions[rest], path)
            # in units of the mean task spacing, so the rule scales with the task count
            extra = rest[cost < self.on_the_way / math.sqrt(max(view.num_tasks, 1))]
            if len(extra):
                route = route_on(self.router, view, np.concatenate([mine, extra]))
        return route


def toy_view() -> RobotView:
    """A view of three tasks and one heard neighbour: planning it compiles what a plan runs."""
    return RobotView(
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
        fleet_depots=np.array([[0.5, 0.5], [0.9, 0.9]]),
        num_tasks=3,
    )
