"""HALO online: each robot allocates what it knows on board, with no central planner.

Policies:

``halo`` (default): the roster prior (:mod:`halo_vrp.online.prior`) plus the network on the
local subgraph. Before the mission every robot computes the same split of the square among the
whole fleet from the published depots: the HALO allocator (the shipped ``default`` network,
greedy) on a grid of virtual tasks, then a fixed number of min-max polish iterations. A task's
*holder* is the robot whose plan last held it, as far as the ego robot knows (plans travel in
messages and are passed on, :attr:`RobotView.claims`), else its owner in the prior: a handover
sticks after the robots part. Alone, a robot routes the tasks it holds (position -> share ->
depot), plus others' tasks that lie on its way (cheapest insertion under ``on_the_way``). When
it hears radio neighbours, its local subgraph is itself, those neighbours and the tasks any of
them holds; the ``online`` network splits it (SPEC section 4) and the split is kept where it
shortens the group's longest known route (:meth:`HaloOnline.guarded_split`), else each keeps
what it holds; the robot remembers that split while it hears the same neighbours and their pool
gains no task, so the network runs when the group or its work changes, not at every replan. It
explores only its own part and waits at its depot with nothing to do (without the beacon, at the
centre of the square: ``rally``). It takes another robot's task only when its own share is empty
and that holder is overdue (``patience`` times the owner's expected route length has passed) or
believed crashed (seen stopped away from its depot, or heard of), or, with nothing else it may
take, when the task is within ``idle_reach`` mean task spacings of it; it explores the others'
parts only after ``patience`` times the longest expected route (a crashed robot's part at once):
that is how the tasks of a crashed robot, or of an owner that never learns of them, get done. A
robot that crashes while waiting at its depot is not spotted; its part waits until it is
overdue. ``halo-prior`` is the same without the radio split (the prior alone decides),
``roster`` that with the sweep construction in place of the network, so the network's part stays
visible.

``halo-local`` (and ``halo-radio``, without silent nodes): the ego robot builds its local
subgraph with the shared graph builder (:func:`halo_vrp.graph.build_graph`) from itself and the
radio neighbours it hears, runs the ``online`` weights (the default network fine-tuned on local
views, ``benchmarks/train_online.py``) and routes its own share. A robot seen within ``r`` but
not heard (a silent node) gets no share through the network (their views differ, so shares get
lost or doubled); instead the ego robot leaves a task to a silent robot that is nearer to it
and sees it, a symmetric rule both reach without a message. With no robot node but the ego one
the allocation is "all mine" (own-route), and a robot whose share is empty takes every known
outstanding task (``idle_help``), so no task stalls.

Measured at (10 robots, 100 tasks, tau 0.05, r 0.3) on tuning seeds 1000-1019 (the bench uses
0-19), before crash spotting was added: ``roster`` completion / makespan 1.246 / 1.469; with
the radio split (network) 1.285 / 1.519. Choices inside the prior policies, same seeds:
helping overdue owners while still busy made hidden 50 % worse (1.845 vs 1.696); patrolling
one's own part instead of waiting at the depot made both worse (1.513 / 1.697 at hidden 0 /
50 %); patience 1.0 hurt without faults (1.549) but lowered the makespan with 20 % crashes
and 30 % loss (2.48 vs 2.75), patience 2.0 raised it (3.54). Session 4, same seeds, hidden 0
(completion / makespan): ``halo-prior`` 1.248 / 1.495; ``halo`` with the unguarded, transient
split 1.305 / 1.572, guarded 1.274 / 1.531, guarded with sticky handovers 1.253 / 1.502, and
with tasks on the way 1.221 / 1.468 (``halo-prior`` with both 1.238 / 1.479); hidden 50 %
makespan 1.714 for ``halo``, 1.719 for ``halo-prior`` (1.753 before). An on-the-way threshold
fixed at 0.05 instead of half a task spacing ruined (100, 1000) (completion 0.71 vs 0.42 on
seed 1000: the parts are small there). Waiting at one's part's centroid when fewer tasks are
known there than its area share predicts made hidden 50 % worse (1.780 vs 1.753).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields, replace
from functools import cache

import numpy as np
import torch

from halo_vrp.errors import HaloError
from halo_vrp.online.policies import RobotView, StandingOrders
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


@cache
def _shipped_model(name: str):
    from halo_vrp.solve import halo_model

    model = halo_model(name)
    model.eval()
    return model


TRACED_MIN_TASKS = 2  # the traced network is used from this many tasks on (_traced_model)


@cache
def _traced_model(name: str):
    """``_shipped_model(name)`` traced by ``torch.jit.trace`` and frozen, or ``None``.

    At batch 1 the network's forward is about 600 small ops, and in eager mode Python dispatch
    is most of its ~8 ms; the frozen trace runs the same ops in 2.5x less time. The trace
    records sizes as traced values, so it holds for any robot and task count except where
    the forward branches on the task count in Python (no task; fewer than the two nearest
    neighbours of the spacing estimate): it is used from :data:`TRACED_MIN_TASKS` tasks on.
    It is checked against the eager model on shapes unlike the traced one, and not used on
    any difference or if tracing fails (some custom checkpoint); a network with ``hull`` or
    ``own-set`` load feedback (the shipped ``default``), whose rounds run in numba outside any
    trace, is not traced. Results are bit-identical.
    """
    from halo_vrp.graph import GraphBatch, build_graph
    from halo_vrp.load_rounds import HARD_ESTIMATES

    model = _shipped_model(name)
    if model.config.load_rounds and model.config.load_estimate in HARD_ESTIMATES:
        return None  # its rounds run in numba, which a trace would freeze into constants
    names = [f.name for f in fields(GraphBatch)]

    class _Forward(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = model

        def forward(self, *tensors):
            return self.net(GraphBatch(*tensors))

    def graph(m: int, n: int, seed: int):
        rng = np.random.default_rng(seed)
        xy = rng.random((3, m + n, 2))
        return build_graph(xy[None, 0, :m], xy[None, 1, :m], xy[None, 2, m:], k=model.config.knn)

    try:
        # the trace warns about those Python branches (the check below is what guards them),
        # and torch 2.13 calls tracing deprecated (were it gone, the eager model runs)
        with torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            sample = graph(3, 24, 0)
            traced = torch.jit.trace(
                _Forward().eval(), tuple(getattr(sample, k) for k in names), check_trace=False
            )
            traced = torch.jit.freeze(traced.eval())
            for m, n, seed in ((2, TRACED_MIN_TASKS, 1), (7, 150, 2)):
                g = graph(m, n, seed)
                if not torch.equal(traced(*(getattr(g, k) for k in names)), model(g)):
                    return None
    except Exception:  # noqa: BLE001 - any failure to trace just means the eager model
        return None
    return lambda g: traced(*(getattr(g, k) for k in names))


PRIORS = ("halo", "sweep")


@dataclass(frozen=True)
class HaloOnline:
    """The HALO online policies (module docstring).

    Parameters
    ----------
    prior
        Construction of the roster prior (``"halo"``: the policy ``halo``; ``"sweep"``: the
        policy ``roster``), or ``None`` for the local-subgraph network (``halo-local``).
    silent
        Without a prior: defer to the robots seen within ``r`` but not heard (``halo-local``);
        ``False``: radio neighbours only (``halo-radio``).
    weights
        Without a prior: shipped weights by name (``"online"``, ``"default"``, ``"paper"``) or
        a checkpoint path.
    patience
        With a prior: an owner is overdue after ``patience`` times its expected route length,
        and a robot explores beyond its own part after ``patience`` times the longest one.
    radio_split
        With a prior: the network splits the radio group's tasks (``halo``); ``False``: the
        prior alone (``halo-prior``).
    split_guard
        Keep the network's split only where it shortens the group's longest known route
        (:meth:`guarded_split`); ``False``: always keep it.
    on_the_way
        With a prior: the robot also takes tasks held by others whose cheapest insertion into
        its route costs less than this many mean task spacings ``1 / sqrt(N)`` (they lie on
        its way); 0 turns it off.
    idle_help
        Without a prior: a robot with an empty share routes every known outstanding task.
    idle_reach
        With a prior: a robot with nothing it may take (its own share empty, no holder overdue)
        takes the known tasks closer to it than this many mean task spacings ``1 / sqrt(N)``;
        0 turns it off.
    remember_split
        With a prior and the radio split: keep the group's split while the group stays the
        same and its pool gains no task (:meth:`_group_split`); ``False``: split at every
        replan.
    rally
        With a prior, in a world without the beacon (the local rule): a robot with nothing to
        do waits at the centre of the square instead of at its depot. The robots part the
        square, so alone each would have to sweep all of it to learn that the mission is over;
        waiting together they pool what each saw of its own part. With the beacon they wait at
        their depots (``False``: in both worlds).
    router
        Routes the ego robot's share; the numba router without kicks by default (replans are
        frequent and small).
    """

    prior: str | None = "halo"
    silent: bool = True
    weights: str = "online"
    patience: float = 1.3
    radio_split: bool = True
    split_guard: bool = True
    on_the_way: float = 0.5
    idle_help: bool = True
    idle_reach: float = 1.0
    remember_split: bool = True
    rally: bool = True
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))

    def __post_init__(self) -> None:
        if self.prior is not None and self.prior not in PRIORS:
            raise HaloError(f"unknown roster prior {self.prior!r}; choose from {', '.join(PRIORS)}")
        if not self.patience > 0:
            raise HaloError(f"patience must be positive, got {self.patience}")

    @property
    def name(self) -> str:
        if self.prior == "sweep":
            return "roster"
        if self.prior == "halo":
            return "halo" if self.radio_split else "halo-prior"
        return "halo-local" if self.silent else "halo-radio"

    @property
    def uses_neighbours(self) -> bool:
        return self.prior is None or self.radio_split

    @property
    def uses_silent(self) -> bool:
        return self.prior is None and self.silent

    def warm_up(self) -> None:
        """Load the weights and compile the router before any replan is timed."""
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
        from halo_vrp.graph import build_graph

        model = _shipped_model(self.weights)
        robots = np.concatenate([view.position[None], view.neighbour_positions])
        depots = np.concatenate([view.depot[None], view.neighbour_depots])
        with torch.inference_mode():
            # infinite radii: inside the radio group every robot knows every task
            g = build_graph(
                robots[None],
                depots[None],
                view.task_positions[None],
                tau=math.inf,
                r=math.inf,
                k=model.config.knn,
            )
            traced = _traced_model(self.weights) if len(view.task_ids) >= TRACED_MIN_TASKS else None
            logp = model(g) if traced is None else traced(g)
            return logp[0].argmax(-1).numpy()  # (k,): robot index in the group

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

        With ``remember_split`` the split is decided when the group or its pool changes and
        remembered (``view.memory``) while the same group stays together and its pool only
        loses tasks (done ones): the robots have moved since, but the split they agreed on
        stands, as a handover sticks. Measured at (100 robots, 1000 tasks), about half the
        network calls of a run came with the group and pool of the robot's previous one.
        """
        ids = view.task_ids[pool]
        memory = view.memory if self.remember_split else None
        if memory is not None:
            past = memory.get("split")
            if past is not None and np.array_equal(past[0], group):
                at = np.searchsorted(past[1], ids).clip(max=len(past[1]) - 1)
                if (past[1][at] == ids).all():
                    return past[2][at]
        local = _restrict(view, pool)
        split = self.guarded_split(local, holder) if self.split_guard else self.network_split(local)
        to = group[split]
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
        rally = np.array([0.5, 0.5]) if self.rally else None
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
                # the local subgraph: the ego robot, the neighbours it hears, and the tasks any
                # of them holds (or a crashed robot held); the network splits it (SPEC
                # section 4). Overdue outsiders' tasks stay out: late in a mission every owner
                # is overdue, and pooling them all pulls the group across the square.
                group = np.concatenate([[view.robot], view.neighbour_ids])
                in_group = _member(holder, group, len(view.roster))
                pool = np.flatnonzero(in_group | crashed)
                mine = pool[:0]
                if len(pool):
                    mine = pool[self._group_split(view, group, pool, holder[pool]) == view.robot]
                return mine if len(mine) else np.flatnonzero(free & ~in_group)
            return np.flatnonzero(own) if own.any() else np.flatnonzero(free)
        mine = self.network_share(view)
        if not self.silent or len(view.silent_positions) == 0 or len(mine) == 0:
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
        if len(mine) == 0 and self.idle_help and self.prior is None:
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
            a, b = path[:-1], path[1:]  # (L+1, 2) legs
            rest = np.setdiff1d(np.arange(len(view.task_ids)), mine)
            x = view.task_positions[rest][:, None]  # (q, 1, 2)
            cost = (
                np.hypot(*(x - a).transpose(2, 0, 1))
                + np.hypot(*(x - b).transpose(2, 0, 1))
                - np.hypot(*(b - a).T)
            ).min(axis=1)
            # in units of the mean task spacing, so the rule scales with the task count
            extra = rest[cost < self.on_the_way / math.sqrt(max(view.num_tasks, 1))]
            if len(extra):
                route = self._route(view, np.concatenate([mine, extra]))
        return view.task_ids[route]
