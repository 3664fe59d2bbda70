"""HALO online: each robot allocates what it knows among the robots around it, on board.

The ego robot builds its local subgraph with the shared graph builder
(:func:`halo_vrp.graph.build_graph`): its robot nodes are the ego robot and the radio
neighbours it hears this step, its task nodes the outstanding tasks it knows (the neighbours
know them too: knowledge is merged on contact, so every robot node gets every task edge). The
network allocates every task to one of these robots; the ego robot routes its own share
(position -> share -> depot) with the numba router and moves. Its neighbours run the same
computation on (nearly) the same merged knowledge, so their predicted shares are what they do.

Silent nodes (``silent=True``, the ``halo`` policy): a robot seen within ``r`` but not heard
shows its position (its depot is the fleet's published home) but not its plan or knowledge.
Measured, giving such robots a share through the network does not pay (their views differ from
the ego's, so shares get lost or doubled; see ``benchmarks/results/online.md``). What does pay:
the ego robot leaves a task out of its share when a silent robot is nearer to it and sees it.
That rule is symmetric, so two robots that see each other agree on it without a message.

Three more rules keep the decentralised split safe:

- With no robot node but the ego one the allocation is "all mine": HALO reduces to own-route,
  and the network is skipped (same result, no cost).
- A robot whose share is empty takes every known outstanding task (own-route), so a task left
  to a robot that never learns of it cannot stall the mission (``idle_help``).
- The weights are the ``online`` ones: the default network fine-tuned on local views
  (:mod:`halo_vrp.train.views`, ``benchmarks/train_online.py``), where robots stand away from
  their depots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
        Defer to the robots seen within ``r`` but not heard (``halo``); ``False``: radio
        neighbours only (``halo-radio``).
    weights
        Shipped weights by name (``"online"``, ``"default"``, ``"paper"``) or a checkpoint path.
    idle_help
        A robot with an empty share routes every known outstanding task.
    router
        Routes the ego robot's share; the numba router without kicks by default (replans are
        frequent and small).
    """

    silent: bool = True
    weights: str = "online"
    idle_help: bool = True
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    uses_neighbours: ClassVar[bool] = True

    @property
    def name(self) -> str:
        return "halo" if self.silent else "halo-radio"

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
            neighbour_ids=np.array([1]),
            neighbour_positions=np.array([[0.52, 0.5]]),
            neighbour_depots=np.array([[0.9, 0.9]]),
            neighbour_plans=(np.zeros(0, np.int64),),
            neighbour_links=np.zeros((1, 1), bool),
        )
        self.plan(view)

    def network_share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the network gives the ego robot among its radio group."""
        k = len(view.task_ids)
        if len(view.neighbour_ids) == 0 or k == 0:
            return np.arange(k)
        from halo_vrp.graph import build_graph

        model = _shipped_model(self.weights)
        robots = np.concatenate([view.position[None], view.neighbour_positions])
        depots = np.concatenate([view.depot[None], view.neighbour_depots])
        with torch.no_grad():
            # infinite radii: inside the radio group every robot knows every task
            g = build_graph(
                robots[None],
                depots[None],
                view.task_positions[None],
                tau=math.inf,
                r=math.inf,
                k=model.config.knn,
            )
            assign = model(g)[0].argmax(-1).numpy()  # (k,): robot index in the group
        return np.flatnonzero(assign == 0)

    def share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the ego robot takes, shape ``(j,)``, ascending."""
        mine = self.network_share(view)
        if not self.silent or len(view.silent_positions) == 0 or len(mine) == 0:
            return mine
        pts = view.task_positions[mine]  # (j, 2)
        own = np.hypot(*(pts - view.position).T)  # (j,)
        other = np.hypot(*(pts[:, None] - view.silent_positions[None]).transpose(2, 0, 1))
        defer = ((other < own[:, None]) & (other < view.obs_radius)).any(axis=1)
        return mine[~defer]

    def plan(self, view: RobotView) -> np.ndarray:
        mine = self.share(view)
        if len(mine) == 0 and self.idle_help:
            mine = np.arange(len(view.task_ids))
        if len(mine) == 0:
            return np.zeros(0, dtype=np.int64)
        order, _ = self.router.route(
            view.position[None],
            view.depot[None],
            view.task_positions[mine][None],
            np.array([len(mine)]),
        )
        return view.task_ids[mine[order[0, : len(mine)]]]
