"""``halo-local``: the network on each robot's local subgraph, with silent nodes.

The ego robot builds its local subgraph from itself and the radio neighbours it hears, runs the
``online`` weights and routes its own share. A robot seen within ``obs_radius`` but not heard (a
silent node) gets no share through the network (their views differ, so shares would get lost or
doubled); instead the ego robot leaves a task to a silent robot that is nearer to it and sees it, a
symmetric rule both reach without a message. With no robot node but the ego one the allocation is
"all mine" (own-route), and a robot whose share is empty takes every known outstanding task, so no
task stalls.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from halo_vrp.online.contract import Policy, RobotView
from halo_vrp.online.policies.geometry import route_on
from halo_vrp.online.policies.roster import toy_view
from halo_vrp.routing import NumbaRouter, Router


@dataclass(frozen=True)
class HaloLocal(Policy):
    """The network on each robot's local subgraph (module docstring).

    Parameters
    ----------
    weights
        The network: shipped weights by name (``"online"``, ``"default"``, ``"paper"``) or a
        checkpoint path.
    router
        Routes the ego robot's share; the numba router without kicks by default (replans are
        frequent and small).
    """

    weights: str = "online"
    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    name = "halo-local"
    uses_neighbours = True
    uses_silent = True

    @property
    def stateless(self) -> bool:
        # the traced networks are keyed by their inputs; another router may keep state
        return type(self.router) is NumbaRouter

    def warm_up(self) -> None:
        """Load and trace the weights and compile the router before any replan is timed."""
        from halo_vrp.allocator import traced  # torch: only a policy that runs the network

        traced.warm_up(self.weights)
        self.plan(toy_view())

    def network_share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the network gives the ego robot among its radio group."""
        k = len(view.task_ids)
        if len(view.neighbour_ids) == 0 or k == 0:
            return np.arange(k)
        return np.flatnonzero(self.network_split(view) == 0)

    def network_split(self, view: RobotView) -> np.ndarray:
        """The network's allocation of the view's tasks, shape ``(k,)``: 0 is the ego robot,
        ``1 + j`` its neighbour ``j``."""
        from halo_vrp.online.policies.network import group_split

        starts = np.concatenate([view.position[None], view.neighbour_positions])
        ends = np.concatenate([view.depot[None], view.neighbour_depots])
        return group_split(self.weights, starts, ends, view.task_positions)

    def share(self, view: RobotView) -> np.ndarray:
        """Indices into ``view.task_ids`` the ego robot takes, shape ``(j,)``, ascending: the
        network's share of its local subgraph, less what a nearer silent robot sees."""
        mine = self.network_share(view)
        if len(view.silent_positions) == 0 or len(mine) == 0:
            return mine
        pts = view.task_positions[mine]  # (j, 2)
        own = np.hypot(*(pts - view.position).T)  # (j,)
        other = np.hypot(*(pts[:, None] - view.silent_positions[None]).transpose(2, 0, 1))
        defer = ((other < own[:, None]) & (other < view.obs_radius)).any(axis=1)
        return mine[~defer]

    def plan(self, view: RobotView) -> np.ndarray:
        mine = self.share(view)
        if len(mine) == 0:  # idle: help with everything it knows
            mine = np.arange(len(view.task_ids))
        if len(mine) == 0:
            return np.zeros(0, dtype=np.int64)
        return view.task_ids[route_on(self.router, view, mine)]
