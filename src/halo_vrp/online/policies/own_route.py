"""Own-route: every robot routes every outstanding task it knows, ignoring the others."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from halo_vrp.online.contract import Policy, RobotView
from halo_vrp.routing import NumbaRouter, Router


@dataclass(frozen=True)
class OwnRoute(Policy):
    """Every robot routes all the outstanding tasks it knows: position -> tasks -> depot.

    What HALO online reduces to with no neighbour in range. ``router`` defaults to the numba
    router without kicks: replans are frequent and each is a warm start's worth of change.
    """

    router: Router = field(default_factory=lambda: NumbaRouter(kicks=0))
    name: ClassVar[str] = "own-route"

    @property
    def stateless(self) -> bool:
        # another router may keep state or read the clock; a forked world must repeat the run
        return type(self.router) is NumbaRouter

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
