"""What a robot may plan from (:class:`RobotView`), the policy interface, and the simple policies.

A policy sees only the ego robot's knowledge and returns the ego robot's tasks in visiting
order. The simulator calls it only when that knowledge changes (see
:class:`halo_vrp.online.world.World`), so a policy may be as slow as a replan budget allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numba as nb
import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.routing import NumbaRouter, Router


@dataclass(frozen=True)
class RobotView:
    """Everything the ego robot knows when it replans.

    Attributes
    ----------
    time
        Simulation time.
    robot
        The ego robot's index.
    position, depot
        Shape ``(2,)``.
    task_ids
        Shape ``(k,)``, int64: the outstanding tasks the robot knows of (seen or heard of, not
        known done), ascending.
    task_positions
        Shape ``(k, 2)``.
    neighbour_ids
        Shape ``(m,)``, int64: robots whose message reached the ego robot this step.
    neighbour_positions, neighbour_depots
        Shape ``(m, 2)``.
    neighbour_plans
        ``m`` arrays of task ids: each neighbour's plan as it last sent it.
    neighbour_links
        Shape ``(m, m)``, bool: which neighbours are within radio range of each other (by their
        positions, which the ego robot knows).
    silent_positions, silent_depots
        Shape ``(s, 2)``: robots seen within the observation radius but not heard; filled only
        for a policy whose ``uses_silent`` is true, else empty. A robot's depot is its published
        home: the fleet's roster is known before the mission.
    obs_radius, comm_radius
        ``r`` and ``tau`` of the mission.
    roster
        Shape ``(M, 2)``: every robot's depot (published before the mission).
    num_tasks
        ``N`` of the mission.
    crashed
        Robots the ego robot believes crashed (seen or heard of), int64.
    claims
        Shape ``(k,)``, int64: for each task, the robot whose plan last held it as far as the
        ego robot knows (its own plans, and others' plans heard directly or passed on), ``-1``
        for none.
    memory
        The ego robot's on-board memory: a dict that persists between its replans (the world
        keeps one per robot), where a policy may keep what it decided before; ``None``: none.
        Values put there must not be changed in place (a forked world copies the dict only).
    """

    time: float
    robot: int
    position: np.ndarray
    depot: np.ndarray
    task_ids: np.ndarray
    task_positions: np.ndarray
    neighbour_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    neighbour_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    neighbour_depots: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    neighbour_plans: tuple[np.ndarray, ...] = ()
    neighbour_links: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    silent_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    silent_depots: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    obs_radius: float = math.inf
    comm_radius: float = math.inf
    roster: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    num_tasks: int = 0
    crashed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    claims: np.ndarray | None = None
    memory: dict | None = None


@dataclass(frozen=True)
class StandingOrders:
    """What a policy fixes for the whole fleet before the mission, from the roster alone.

    Attributes
    ----------
    cells
        Shape ``(M, C)``, bool: the coverage cells robot ``i`` owns. Until ``roam_after[i]`` a
        robot with nothing to do explores only its own cells (and those of robots it believes
        crashed) not yet seen in its current sweep, and waits at its depot when there are none;
        afterwards it explores everywhere (those cells first). A world with standing orders
        also lets robots spot crashed robots they see and tell each other (``RobotView.crashed``).
    roam_after
        Shape ``(M,)``: see ``cells``.
    wake_times
        Shape ``(k,)``: times at which every robot replans even if it learned nothing (a plan
        that depends on the clock).
    rally
        Shape ``(2,)`` or ``None``: in a world without the beacon (the local rule), where a
        robot waits instead of its depot, so that waiting robots meet and pool what they saw.
    """

    cells: np.ndarray
    roam_after: np.ndarray
    wake_times: np.ndarray
    rally: np.ndarray | None = None


class Policy(Protocol):
    """Plans the ego robot's route from its :class:`RobotView`.

    ``uses_neighbours``: whether the plan depends on the neighbours (then a change of neighbour
    set or of their plans triggers a replan). ``uses_silent``: whether the view should carry the
    robots seen but not heard. An optional ``warm_up()`` method is called before the run, so
    loading weights or compiling is not counted as replanning time. An optional ``central``
    attribute, true for a central planner (not a decentralised one), gives every robot's view
    all active tasks and every other alive robot as a neighbour, with its current plan. An
    optional ``standing_orders(roster, cell_centres, num_tasks)`` method returns
    :class:`StandingOrders` (or ``None``) for the world's exploration.
    """

    name: str
    uses_neighbours: bool
    uses_silent: bool

    def plan(self, view: RobotView) -> np.ndarray:
        """Task ids, a subset of ``view.task_ids``, in visiting order (shape ``(j,)``, int64)."""
        ...


@dataclass(frozen=True)
class OwnRoute:
    """Every robot routes all the outstanding tasks it knows: position -> tasks -> depot.

    What HALO online reduces to with no neighbour in range. ``router`` defaults to the numba
    router without kicks: replans are frequent and each is a warm start's worth of change.
    """

    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    name: ClassVar[str] = "own-route"
    uses_neighbours: ClassVar[bool] = False
    uses_silent: ClassVar[bool] = False

    def warm_up(self) -> None:
        """Compile the router before any replan is timed."""
        pts = np.array([[[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]])
        self.router.route(np.full((1, 2), 0.5), np.full((1, 2), 0.5), pts, np.array([3]))

    def plan(self, view: RobotView) -> np.ndarray:
        k = len(view.task_ids)
        if k == 0:
            return np.zeros(0, dtype=np.int64)
        order, _ = self.router.route(
            view.position[None], view.depot[None], view.task_positions[None], np.array([k])
        )
        return view.task_ids[order[0, :k]]


def nearest_chain(start: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Nearest-neighbour order of ``points`` (shape ``(k, 2)``) from ``start`` (shape ``(2,)``).

    Ties go to the lower index, so the order is deterministic. Returns shape ``(k,)``, int64.
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    return _nearest_chain(float(start[0]), float(start[1]), points)


@nb.njit(cache=True)
def _nearest_chain(x: float, y: float, points: np.ndarray) -> np.ndarray:
    """:func:`nearest_chain` from ``(x, y)``, compiled.

    Compiled because a greedy run makes thousands of chains over up to ``N`` tasks, and the
    Python loop of one ``argmin`` per step dominated the whole simulation. It computes what
    that loop did, bit for bit: the same ``hypot`` of the same differences, and the first
    minimum wins (``argmin``'s tie rule; entries already taken count as ``inf``).
    """
    k = points.shape[0]
    left = np.ones(k, dtype=np.bool_)
    order = np.empty(k, dtype=np.int64)
    for step in range(k):
        best, j = np.inf, 0
        for t in range(k):
            if left[t]:
                d = np.hypot(points[t, 0] - x, points[t, 1] - y)
                if d < best:
                    best, j = d, t
        order[step] = j
        left[j] = False
        x, y = points[j, 0], points[j, 1]
    return order


@dataclass(frozen=True)
class Greedy:
    """Go to the nearest known outstanding task, then the nearest from there, and so on.

    The whole nearest-neighbour chain is the plan, so a robot that completes its target mid-step
    goes on to the next one in the same step.
    """

    name: ClassVar[str] = "greedy"
    uses_neighbours: ClassVar[bool] = False
    uses_silent: ClassVar[bool] = False

    def plan(self, view: RobotView) -> np.ndarray:
        return view.task_ids[nearest_chain(view.position, view.task_positions)]


def get_policy(name: str) -> Policy:
    """The policy registered as ``name``.

    ``"halo"`` (HALO online: the roster prior, the network splitting the radio group's tasks),
    ``"halo-prior"`` (the roster prior alone), ``"roster"`` (the same by the sweep
    construction), ``"halo-local"`` (HALO on the local subgraph, with silent robot nodes),
    ``"halo-radio"`` (the same, radio neighbours only), ``"own-route"``, ``"greedy"``,
    ``"cbba"`` or ``"ortools-rh"`` (central receding horizon). The offline oracle is not a
    policy: see :func:`halo_vrp.online.oracle.oracle_result`.
    """
    # these modules build on this one
    from halo_vrp.online.cbba import CBBA
    from halo_vrp.online.central import OrtoolsRH, PolishRH
    from halo_vrp.online.halo import HaloOnline

    policies = {
        "halo": HaloOnline,
        "halo-prior": lambda: HaloOnline(radio_split=False),
        "roster": lambda: HaloOnline(prior="sweep", radio_split=False),
        "halo-local": lambda: HaloOnline(prior=None),
        "halo-radio": lambda: HaloOnline(prior=None, silent=False),
        "own-route": OwnRoute,
        "greedy": Greedy,
        "cbba": CBBA,
        "ortools-rh": OrtoolsRH,
        "polish-rh": PolishRH,
    }
    try:
        return policies[name]()
    except KeyError:
        raise HaloError(
            f"unknown online policy {name!r}; choose one of {', '.join(sorted(policies))}"
        ) from None
