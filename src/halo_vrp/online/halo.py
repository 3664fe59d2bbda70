"""HALO online: each robot allocates what it knows among the robots it knows, on board.

The ego robot builds its local subgraph with the shared graph builder
(:func:`halo_vrp.graph.build_graph`): its robot nodes are the ego robot, the radio neighbours it
hears this step and, with ``silent=True``, the robots it sees within ``r`` but does not hear
(their position is visible; their depot is the fleet's published home, their plan unknown).
Its task nodes are the outstanding tasks it knows. The shipped network allocates every task to
one of these robots; the ego robot routes its own share (position -> share -> depot) with the
numba router and moves. Its neighbours run the same computation on (nearly) the same merged
knowledge, so their predicted shares are what they will actually do.

Two rules make the decentralised split safe:

- With no other robot in view the allocation is trivially "all mine": HALO reduces to
  own-route, and the network is skipped (same result, no cost).
- A task allocated to another robot is only left to it while the ego robot has work of its
  own. A robot whose share is empty takes every known outstanding task (own-route), so a task
  predicted for a robot that never learns of it cannot stall the mission; ``idle_help=False``
  turns this off to measure it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cache
from typing import ClassVar

import numpy as np
import torch

from halo_vrp.online.policies import RobotView
from halo_vrp.routing import NumbaRouter, Router


@cache
def _shipped_model(name: str):
    from halo_vrp.solve import halo_model

    model = halo_model(name)
    model.eval()
    return model


@dataclass(frozen=True)
class HaloOnline:
    """The HALO online policy (module docstring).

    Parameters
    ----------
    silent
        Add the robots seen within ``r`` but not heard as silent robot nodes.
    weights
        Shipped weights by name (``"default"``, ``"paper"``) or a checkpoint path.
    idle_help
        A robot with an empty share routes every known outstanding task.
    router
        Routes the ego robot's share; the numba router without kicks by default (replans are
        frequent and small).
    """

    silent: bool = False
    weights: str = "default"
    idle_help: bool = True
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    uses_neighbours: ClassVar[bool] = True

    @property
    def name(self) -> str:
        return "halo-silent" if self.silent else "halo"

    @property
    def uses_silent(self) -> bool:
        return self.silent

    def warm_up(self) -> None:
        """Load the weights and compile the router before any replan is timed."""
        view = RobotView(
            time=0.0,
            robot=0,
            position=np.array([0.5, 0.5]),
            depot=np.array([0.5, 0.5]),
            task_ids=np.arange(3),
            task_positions=np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]),
            silent_positions=np.array([[0.6, 0.5]]),
            silent_depots=np.array([[0.6, 0.5]]),
            obs_radius=1.0,
        )
        HaloOnline(silent=True, weights=self.weights, router=self.router).plan(view)

    def share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the network gives the ego robot, shape ``(j,)``."""
        k = len(view.task_ids)
        robots = [view.position[None], view.neighbour_positions]
        depots = [view.depot[None], view.neighbour_depots]
        if self.silent:
            robots.append(view.silent_positions)
            depots.append(view.silent_depots)
        robots, depots = np.concatenate(robots), np.concatenate(depots)
        if len(robots) == 1 or k == 0:
            return np.arange(k)
        from halo_vrp.graph import build_graph

        model = _shipped_model(self.weights)
        with torch.no_grad():
            g = build_graph(
                robots[None],
                depots[None],
                view.task_positions[None],
                tau=math.inf,
                r=math.inf,
                k=model.config.knn,
            )
            # The ego robot and the robots it hears know every task it knows (knowledge is
            # merged on contact): their task-robot edges are complete. A silent robot is only
            # known to see the tasks within r of it, so it may only be given those.
            heard = 1 + len(view.neighbour_ids)
            far = np.hypot(*(view.task_positions[None] - robots[heard:, None]).transpose(2, 0, 1))
            edges = g.task_robot.clone()
            edges[0, heard:] &= torch.as_tensor(far < view.obs_radius)
            g = replace(g, task_robot=edges)
            assign = model(g)[0].argmax(-1).numpy()  # (k,): robot index in the local view
        return np.flatnonzero(assign == 0)

    def plan(self, view: RobotView) -> np.ndarray:
        mine = self.share(view)
        if len(mine) == 0 and self.idle_help:
            mine = np.arange(len(view.task_ids))
        if len(mine) == 0:
            return np.zeros(0, dtype=np.int64)
        pts = view.task_positions[mine]
        order, _ = self.router.route(
            view.position[None], view.depot[None], pts[None], np.array([len(mine)])
        )
        return view.task_ids[mine[order[0, : len(mine)]]]
