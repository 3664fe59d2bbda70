"""The plug-in contract of the online simulator: what a robot plans from, and a policy.

A policy sees only the ego robot's knowledge (``RobotView``) and returns the ego robot's
tasks in visiting order. The robot side calls it only when that knowledge changes (see
``halo_vrp.online.robot.robots.Robots.decide``), so a policy may be as slow as a replan
budget allows.
Policies subclass ``Policy`` and override what they need; this module imports no policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np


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
    silent_ids
        Shape ``(s,)``, int64: robots seen within the observation radius but not heard,
        ascending; filled only for a policy whose ``Policy.uses_silent`` is true, else empty.
    silent_positions, silent_depots
        Shape ``(s, 2)``: where those robots are, and their depots. A robot's depot is its
        published home: the fleet's depots are known before the mission.
    obs_radius, comm_radius
        ``obs_radius`` and ``comm_radius`` of the mission.
    fleet_depots
        Shape ``(M, 2)``: every robot's depot (published before the mission).
    num_tasks
        ``N`` of the mission.
    crashed
        Robots the ego robot believes crashed (seen or heard of), int64.
    claims
        Shape ``(k,)``, int64: for each task, the robot whose plan last held it as far as the
        ego robot knows (its own plans, and others' plans heard directly or passed on), ``-1``
        for none.
        Plans are versions ordered by (time made, robot id): of two claims on a task the
        greater version wins, so robots that heard the same claims agree on every holder.
    plan
        The ego robot's current plan: what is left of the route it last chose, task ids.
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
    silent_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    silent_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    silent_depots: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    obs_radius: float = math.inf
    comm_radius: float = math.inf
    fleet_depots: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    num_tasks: int = 0
    crashed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    claims: np.ndarray | None = None
    plan: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    memory: dict | None = None


@dataclass(frozen=True)
class StandingOrders:
    """What a policy fixes for the whole fleet before the mission, from the fleet's depots alone.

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


class Policy:
    """Plans the ego robot's route from its ``RobotView``.

    Subclasses implement ``plan`` and override the class attributes and no-op methods
    below where they need more than the defaults.

    Attributes
    ----------
    name
        The name the policy reports (the registry's name for the shipped ones).
    uses_neighbours
        The plan depends on the neighbours: a change of neighbour set or of their plans
        triggers a replan.
    uses_silent
        The view should carry the robots seen but not heard (``RobotView.silent_positions``).
    central
        A central planner, not a decentralised one: every robot's view holds every active
        task and every other alive robot as a neighbour, with its current plan.
    replans_for_done_elsewhere
        A robot replans when it learns that a task outside its plan is done; ``False``: that
        news leaves a busy robot's plan as it is, and only a new task, a task of its plan done
        (by it or another), a crash learned, its plan run out, a change in what its neighbours
        sent, or a standing orders' wake time makes it replan.
    """

    name: ClassVar[str] = "policy"
    uses_neighbours: ClassVar[bool] = False
    uses_silent: ClassVar[bool] = False
    central: ClassVar[bool] = False
    replans_for_done_elsewhere: ClassVar[bool] = True

    @property
    def stateless(self) -> bool:
        """Whether plans depend only on the view (no state kept between calls).

        Then the simulator may run the two mission endings' shared prefix once and fork the
        world (``halo_vrp.online.simulator``); a policy that keeps state sees both worlds'
        calls, in order. ``False`` unless a subclass knows better.
        """
        return False

    def warm_up(self) -> None:
        """Called before the run, so loading weights or compiling is not timed as replanning."""

    def standing_orders(
        self, fleet_depots: np.ndarray, cell_centres: np.ndarray, num_tasks: int
    ) -> StandingOrders | None:
        """What the policy fixes for the fleet before the mission, or ``None`` (the default).

        ``roster``: shape ``(M, 2)``, every robot's depot; ``cell_centres``: shape ``(C, 2)``,
        the coverage cells robots explore over; ``num_tasks``: ``N``.
        """
        return None

    def plan(self, view: RobotView) -> np.ndarray:
        """Task ids, a subset of ``view.task_ids``, in visiting order (shape ``(j,)``, int64)."""
        raise NotImplementedError
