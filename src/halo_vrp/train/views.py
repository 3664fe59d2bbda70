"""Training instances shaped like the online planner's local views.

Online, a robot allocates the tasks it knows among the few robots around it, which stand
somewhere in the square away from their depots, while the offline curriculum only shows robots
at their depots. A local view here: a centre ``c`` uniform in the unit square; ``M`` robots,
the first at ``c`` and the others uniform in the disc of radius ``rho`` around it, ``rho``
drawn per batch from ``robot_radii`` (radio neighbours within ``comm_radius = 0.05``, robots seen
within ``obs_radius = 0.3``);
``N`` tasks uniform in the disc of radius ``task_radius`` around ``c``; every robot's depot
uniform in the square. Points are clipped to the square. Each robot's route runs from where it
stands through its share to its depot, and the cost is the longest route, as online.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.errors import HaloError

FLEETS = (2, 3, 4, 6)
TASKS = (10, 20, 40, 80)


def _disc(rng: np.random.Generator, centre: np.ndarray, count: int, radius: float) -> np.ndarray:
    """``count`` uniform points in discs around ``centre`` (B, 2) -> (B, count, 2), clipped."""
    rho = radius * np.sqrt(rng.random((len(centre), count)))
    phi = 2 * np.pi * rng.random((len(centre), count))
    pts = centre[:, None] + np.stack([rho * np.cos(phi), rho * np.sin(phi)], -1)
    return np.clip(pts, 0.0, 1.0)


def sample_views(
    rng: np.random.Generator,
    batch: int,
    robot_radii: tuple[float, ...] = (0.05, 0.3),
    task_radius: float = 0.45,
    fleets: tuple[int, ...] = FLEETS,
    task_counts: tuple[int, ...] = TASKS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw ``batch`` local views: tasks (B, N, 2), starts (B, M, 2), ends (B, M, 2).

    ``M``, ``N`` and ``rho`` are drawn once per batch from ``fleets``, ``task_counts`` and
    ``robot_radii``.
    """
    if not (min(robot_radii) > 0 and task_radius > 0):
        raise HaloError("robot_radii and task_radius must be positive")
    robot_radius = float(robot_radii[int(rng.integers(len(robot_radii)))])
    m = int(fleets[int(rng.integers(len(fleets)))])
    n = int(task_counts[int(rng.integers(len(task_counts)))])
    centre = rng.random((batch, 2))
    starts = np.concatenate([centre[:, None], _disc(rng, centre, m - 1, robot_radius)], 1)
    tasks = _disc(rng, centre, n, task_radius)
    ends = rng.random((batch, m, 2))
    return tasks, starts, ends
