"""The min-max routing instance: tasks, depots and a fleet, validated at construction."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from halo_vrp.errors import HaloError


def _points(name: str, value, allow_empty: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise HaloError(f"{name} must have shape (n, 2), got {arr.shape}")
    if not allow_empty and len(arr) == 0:
        raise HaloError(f"{name} is empty")
    if not np.isfinite(arr).all():
        bad = int(np.argwhere(~np.isfinite(arr).all(axis=1))[0, 0])
        raise HaloError(f"{name} has a non-finite coordinate at row {bad}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Instance:
    """A min-max multi-robot routing problem.

    Robot ``i`` starts at ``starts[i]`` (offline: its depot), visits its tasks and returns to
    its depot ``depots[i % K]``. Coordinates are in the instance's own units.

    Parameters
    ----------
    tasks
        Task locations, shape ``(N, 2)``.
    depots
        Depot locations, shape ``(K, 2)``; robot ``i`` belongs to depot ``i mod K``.
    num_robots
        Fleet size ``M >= 1``.
    starts
        Optional current robot locations, shape ``(M, 2)``; defaults to the robots' depots.
    name
        Label used in outputs (the file stem for files).
    task_ids, depot_ids
        Node ids as in the input file, shapes ``(N,)`` and ``(K,)``; default: depots first,
        numbered from 1 as in VRPLIB, then tasks.
    """

    tasks: np.ndarray
    depots: np.ndarray
    num_robots: int
    starts: np.ndarray | None = None
    name: str = "instance"
    task_ids: np.ndarray | None = field(default=None)
    depot_ids: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        tasks = _points("tasks", self.tasks, allow_empty=True)
        depots = _points("depots", self.depots)
        if isinstance(self.num_robots, bool) or int(self.num_robots) != self.num_robots:
            raise HaloError(f"number of robots must be an integer, got {self.num_robots!r}")
        m = int(self.num_robots)
        if m < 1:
            raise HaloError(f"number of robots must be at least 1, got {m}")
        object.__setattr__(self, "tasks", tasks)
        object.__setattr__(self, "depots", depots)
        object.__setattr__(self, "num_robots", m)
        if self.starts is not None:
            starts = _points("starts", self.starts)
            if len(starts) != m:
                raise HaloError(f"starts has {len(starts)} rows for {m} robots")
            object.__setattr__(self, "starts", starts)
        k = len(depots)
        depot_ids = np.arange(1, k + 1) if self.depot_ids is None else self.depot_ids
        task_ids = np.arange(k + 1, k + 1 + len(tasks)) if self.task_ids is None else self.task_ids
        for label, ids, n in (("depot_ids", depot_ids, k), ("task_ids", task_ids, len(tasks))):
            ids = np.asarray(ids, dtype=np.int64)
            if ids.shape != (n,):
                raise HaloError(f"{label} must have shape ({n},), got {ids.shape}")
            ids.setflags(write=False)
            object.__setattr__(self, label, ids)
        if len(np.unique(np.concatenate([self.depot_ids, self.task_ids]))) != k + len(tasks):
            raise HaloError("node ids of depots and tasks must be unique")

    @property
    def num_tasks(self) -> int:
        return len(self.tasks)

    @property
    def robot_depots(self) -> np.ndarray:
        """Each robot's depot, shape ``(M, 2)``."""
        return self.depots[np.arange(self.num_robots) % len(self.depots)]

    @property
    def robot_starts(self) -> np.ndarray:
        """Each robot's current location, shape ``(M, 2)``."""
        return self.robot_depots if self.starts is None else self.starts

    @property
    def scale(self) -> float:
        """Side of the bounding square of all nodes (1 when they coincide): the unit of length."""
        pts = np.concatenate([self.tasks, self.depots, self.robot_starts])
        side = float((pts.max(axis=0) - pts.min(axis=0)).max())
        return side if side > 0 else 1.0

    def lower_bound(self) -> float:
        """``max_j min_i |l_i - t_j| + |t_j - d_i|``: no route can beat it."""
        if self.num_tasks == 0:
            return 0.0
        starts, ends = self.robot_starts, self.robot_depots
        to_start = np.linalg.norm(self.tasks[:, None] - starts[None], axis=-1)
        to_end = np.linalg.norm(self.tasks[:, None] - ends[None], axis=-1)
        return float((to_start + to_end).min(axis=1).max())

    def with_robots(self, num_robots: int) -> Instance:
        """The same nodes with another fleet size (robot ``i`` at depot ``i mod K``)."""
        return Instance(
            self.tasks,
            self.depots,
            num_robots,
            name=self.name,
            task_ids=self.task_ids,
            depot_ids=self.depot_ids,
        )
