"""Greedy: each robot chains the nearest known outstanding tasks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from halo_vrp.kernels import kernel
from halo_vrp.online.contract import Policy, RobotView


def nearest_chain(start: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Nearest-neighbour order of ``points`` (shape ``(k, 2)``) from ``start`` (shape ``(2,)``).

    Ties go to the lower index, so the order is deterministic. Returns shape ``(k,)``, int64.
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    return _nearest_chain(float(start[0]), float(start[1]), points)


@kernel(signature="i8[::1](f8, f8, f8[:, ::1])")
def _nearest_chain(x: float, y: float, points: np.ndarray) -> np.ndarray:
    """``nearest_chain`` from ``(x, y)``, compiled.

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
class Greedy(Policy):
    """Go to the nearest known outstanding task, then the nearest from there, and so on.

    The whole nearest-neighbour chain is the plan, so a robot that completes its target mid-step
    goes on to the next one in the same step.
    """

    name: ClassVar[str] = "greedy"
    stateless: ClassVar[bool] = True

    def plan(self, view: RobotView) -> np.ndarray:
        return view.task_ids[nearest_chain(view.position, view.task_positions)]
