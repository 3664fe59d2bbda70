"""Seeded instance generators (``numpy.random.Generator``), all in the unit square."""

from __future__ import annotations

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance

TASK_DISTRIBUTIONS = ("uniform", "clustered")
DEPOT_MODES = ("centre", "uniform", "per-robot")


def sample_tasks(rng: np.random.Generator, n: int, distribution: str = "uniform") -> np.ndarray:
    """Task locations, shape ``(n, 2)``.

    ``clustered``: a Gaussian mixture of 3-8 clusters (std 0.05-0.1) clipped to the square, the
    usual stand-in for demand hot spots.
    """
    if distribution == "uniform":
        return rng.random((n, 2))
    if distribution == "clustered":
        k = int(rng.integers(3, 9))
        centres = rng.random((k, 2))
        std = rng.uniform(0.05, 0.1, size=k)
        which = rng.integers(0, k, size=n)
        return np.clip(centres[which] + rng.normal(size=(n, 2)) * std[which, None], 0.0, 1.0)
    raise HaloError(f"unknown task distribution {distribution!r}; choose from {TASK_DISTRIBUTIONS}")


def sample_depots(rng: np.random.Generator, num_robots: int, mode: str = "centre") -> np.ndarray:
    """Depot locations: one at the centre, one uniform, or one uniform depot per robot."""
    if mode == "centre":
        return np.full((1, 2), 0.5)
    if mode == "uniform":
        return rng.random((1, 2))
    if mode == "per-robot":
        return rng.random((num_robots, 2))
    raise HaloError(f"unknown depot mode {mode!r}; choose from {DEPOT_MODES}")


def generate(
    num_tasks: int,
    num_robots: int,
    *,
    seed: int | np.random.Generator = 0,
    depot: str = "centre",
    distribution: str = "uniform",
    name: str | None = None,
) -> Instance:
    """One random instance; the same seed gives the same instance."""
    if num_tasks < 1:
        raise HaloError(f"number of tasks must be at least 1, got {num_tasks}")
    rng = np.random.default_rng(seed)
    depots = sample_depots(rng, num_robots, depot)
    tasks = sample_tasks(rng, num_tasks, distribution)
    label = name or f"{distribution}_n{num_tasks}_m{num_robots}_{depot}_s{seed}"
    return Instance(tasks, depots, num_robots, name=label)
