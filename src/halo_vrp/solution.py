"""A solution: one ordered route per robot, with its lengths, makespan and validity check."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance


@dataclass
class Solution:
    """Routes for an instance. How they were made (method, time, seed) is the solve's record,
    ``halo_vrp.solve.Result``.

    Parameters
    ----------
    instance
        The problem solved.
    routes
        ``routes[i]`` holds robot ``i``'s task indices (rows of ``instance.tasks``) in visiting
        order; ``len(routes) == instance.num_robots``.
    """

    instance: Instance
    routes: list[np.ndarray]

    def __post_init__(self) -> None:
        self.routes = [np.asarray(r, dtype=np.int64).reshape(-1) for r in self.routes]

    def route_lengths(self) -> np.ndarray:
        """Each robot's route time, shape ``(M,)``, in instance units
        (``Instance.route_time``: the route's length when speeds are 1 and service is 0)."""
        inst = self.instance
        return np.array([inst.route_time(i, r) for i, r in enumerate(self.routes)], float)

    def makespan(self) -> float:
        lengths = self.route_lengths()
        return float(lengths.max()) if len(lengths) else 0.0

    def lower_bound(self) -> float:
        return self.instance.lower_bound()

    def validate(self) -> None:
        """Raise ``HaloError`` unless every task is in exactly one route."""
        inst = self.instance
        if len(self.routes) != inst.num_robots:
            raise HaloError(f"{len(self.routes)} routes for {inst.num_robots} robots")
        flat = np.concatenate(self.routes) if self.routes else np.zeros(0, np.int64)
        if len(flat) and (flat.min() < 0 or flat.max() >= inst.num_tasks):
            raise HaloError("a route holds a task index outside the instance")
        counts = np.bincount(flat, minlength=inst.num_tasks)
        if (counts == 0).any():
            raise HaloError(f"task {int(np.argmin(counts))} is in no route")
        if (counts > 1).any():
            raise HaloError(f"task {int(np.argmax(counts))} is in {int(counts.max())} routes")

    def to_dict(self) -> dict:
        """The routes' part of the solve JSON (node ids of the input file, depots left out;
        docs: file formats)."""
        lengths = self.route_lengths()
        return {
            "instance": self.instance.name,
            "num_robots": self.instance.num_robots,
            "makespan": float(lengths.max()) if len(lengths) else 0.0,
            "lower_bound": self.lower_bound(),
            "routes": [self.instance.task_ids[r].tolist() for r in self.routes],
            "route_lengths": lengths.tolist(),
        }
