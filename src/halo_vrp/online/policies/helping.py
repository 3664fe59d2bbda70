"""Help from the realised load: a robot planning alone takes the tasks in sight of holders whose
routes are longer than its own plus the detour.

A holder's load is its route over the tasks the ego robot knows it holds, from where the ego
robot sees it (else from its depot) to its depot. Robots near one holder price the same load in
one step, so ``Loads`` keeps the routes for the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from halo_vrp.instance import route_length
from halo_vrp.online.contract import RobotView
from halo_vrp.online.policies.geometry import cheapest_insertion, member, route_on
from halo_vrp.routing import Router


@dataclass
class Loads:
    """Other robots' loads as the ego robot prices them, routed by ``router``; ``keep``: kept
    for the step (the stateless numba router gives the same route for the same inputs)."""

    router: Router
    keep: bool
    _cache: dict = field(default_factory=dict, repr=False)

    def help(
        self, view: RobotView, route: np.ndarray, holder: np.ndarray, margin_spacings: float
    ) -> np.ndarray:
        """``route`` (indices into the view's tasks) with the tasks in sight it takes from
        more loaded holders, re-routed; ``holder``: each known task's holder.

        The ego robot takes the last task of a holder's route that it sees while its own route
        plus the detour stays ``margin_spacings`` mean task spacings shorter than what the
        holder has left without it. The holder, not knowing, may still head there; it drops the
        task once it sees it done.
        """
        near = np.hypot(*(view.task_positions - view.position).T) < view.obs_radius
        free = near & (holder != view.robot) & ~member(holder, view.crashed, len(view.fleet_depots))
        free[route] = False
        if not free.any():
            return route
        where = dict(zip(view.silent_ids.tolist(), view.silent_positions, strict=True))
        where.update(zip(view.neighbour_ids.tolist(), view.neighbour_positions, strict=True))
        margin = margin_spacings / math.sqrt(max(view.num_tasks, 1))
        pts = view.task_positions
        in_route = np.zeros(len(pts), dtype=bool)
        in_route[route] = True
        path = np.concatenate([view.position[None], pts[route], view.depot[None]])
        mine = route_length(view.position, view.depot, pts[route])
        # each holder's tasks, ascending: one stable sort instead of a scan per holder
        by_holder = np.argsort(holder, kind="stable")
        bounds = np.searchsorted(holder[by_holder], np.arange(len(view.fleet_depots) + 1))
        cap = self._caps(view, holder, where, in_route) if self.keep else None
        cheapest = np.full(len(pts), np.inf)  # each free task's detour into my route
        cheapest[free] = cheapest_insertion(pts[free], path)
        for j in np.unique(holder[free]).tolist():
            theirs = by_holder[bounds[j] : bounds[j + 1]]
            theirs = theirs[~in_route[theirs]]
            start = where.get(j, view.fleet_depots[j])
            while len(theirs):
                if cap is not None and mine + cheapest[theirs].min() + margin >= cap[j]:
                    break  # no task of j can pass the test below: its load is not routed
                ordered, left = self._load(view, j, start, theirs)
                tail = ordered[free[ordered]]
                if len(tail) == 0:
                    break
                task = tail[-1]
                detour = cheapest_insertion(pts[[task]], path)[0]
                if mine + detour + margin >= left:
                    break
                route = route_on(self.router, view, np.append(route, task))
                in_route[:] = False
                in_route[route] = True
                path = np.concatenate([view.position[None], pts[route], view.depot[None]])
                mine = route_length(view.position, view.depot, pts[route])
                free[task] = False
                theirs = theirs[theirs != task]
                cheapest[:] = np.inf  # a longer path: the cheapest insertions may fall
                cheapest[free] = cheapest_insertion(pts[free], path)
        return route

    def _caps(
        self, view: RobotView, holder: np.ndarray, where: dict, in_route: np.ndarray
    ) -> np.ndarray:
        """A bound on each holder's load (``_load``'s length) without routing it, shape ``(M,)``.

        The numba router inserts each task where the path grows least, so by no more than going
        there and back from an end of the path, and its moves only shorten the path: the load is
        at most the direct leg plus those round trips. At (100, 1000) this bound settled 60 % of
        the loads ``help`` priced, without a route.
        """
        m = len(view.fleet_depots)
        seen = view.fleet_depots.copy()  # where the ego robot puts each holder's path start
        for j, p in where.items():
            seen[j] = p
        held = np.flatnonzero((holder >= 0) & ~in_route)
        own = holder[held]
        pts = view.task_positions[held]
        trips = 2 * np.minimum(
            np.hypot(*(pts - seen[own]).T), np.hypot(*(pts - view.fleet_depots[own]).T)
        )
        legs = np.hypot(*(seen - view.fleet_depots).T)
        # a relative slack: the router's float arithmetic may round a move's gain
        return (legs + np.bincount(own, weights=trips, minlength=m)) * (1 + 1e-9)

    def _load(
        self, view: RobotView, j: int, start: np.ndarray, theirs: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Holder ``j``'s route from ``start`` over ``theirs`` (indices into the view's tasks,
        ascending) to its depot, in visiting order, and its length."""
        pts, home = view.task_positions, view.fleet_depots[j]
        key = (j, start.tobytes(), view.task_ids[theirs].tobytes())
        cache = self._cache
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
            if self.keep:
                cache[key] = hit
        return theirs[hit[0]], hit[1]
