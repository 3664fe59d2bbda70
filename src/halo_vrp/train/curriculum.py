"""The depot-spread curriculum of the seed paper, and the training batches it draws.

Training starts with single-depot instances, the depot at the centre with a near-zero spread.
With progress ``p = min(1, step / ramp_steps)`` the share of multi-depot instances grows to
``p * final_multi`` and their depots spread from the centre to the whole square::

    depot = 0.5 + (U - 0.5) * s(p),   U ~ uniform[0, 1]^2,   s(p) = s_0 + (1 - s_0) p

so at the end half of the instances (``final_multi = 0.5``) give every robot its own uniform
depot and the other half keep one (jittered by ``s_0``) centre depot.

Two options, off by default (the defaults reproduce the batches above exactly):

* ``single_random``: this share of the single-depot instances puts its one depot at
  ``0.5 + (U - 0.5) s(p)`` instead of the centre, so after the ramp it is uniform in the square
  (the setting of the seed-3333 benchmarks: one depot anywhere).
* ``fleet_sizes``: each batch draws its fleet size from these choices (uniformly, one size for
  the whole batch, from the batch's generator) instead of using the given ``num_robots``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from halo_vrp.errors import HaloError


@dataclass(frozen=True)
class Curriculum:
    """Schedule of depot spread and multi-depot share.

    Parameters
    ----------
    ramp_steps
        Steps until the schedule is complete (0: complete from the start).
    start_spread
        ``s_0``: the near-zero spread of the start (and of single-depot instances throughout).
    final_multi
        Share of multi-depot instances at the end of the ramp.
    single_random
        Share of the single-depot instances whose depot spreads like the multi-depot ones
        (uniform in the square after the ramp) instead of staying at the centre (0: none).
    fleet_sizes
        Fleet sizes a batch draws its size from (empty: the ``num_robots`` of the call).
    """

    ramp_steps: int = 1000
    start_spread: float = 0.01
    final_multi: float = 0.5
    single_random: float = 0.0
    fleet_sizes: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.ramp_steps < 0:
            raise HaloError(f"ramp_steps must be non-negative, got {self.ramp_steps}")
        if not (0 <= self.start_spread <= 1 and 0 <= self.final_multi <= 1):
            raise HaloError("start_spread and final_multi must lie in [0, 1]")
        if not 0 <= self.single_random <= 1:
            raise HaloError(f"single_random must lie in [0, 1], got {self.single_random}")
        object.__setattr__(self, "fleet_sizes", check_fleet_sizes(self.fleet_sizes))

    def progress(self, step: int) -> float:
        return 1.0 if self.ramp_steps == 0 else min(1.0, step / self.ramp_steps)

    def spread(self, step: int) -> float:
        return self.start_spread + (1 - self.start_spread) * self.progress(step)

    def multi_share(self, step: int) -> float:
        return self.final_multi * self.progress(step)


def check_fleet_sizes(sizes) -> tuple[int, ...]:
    """``sizes`` as a tuple of positive ints (HaloError otherwise)."""
    try:
        sizes = tuple(sizes)
    except TypeError:
        raise HaloError(f"fleet sizes must be a sequence of integers, got {sizes!r}") from None
    for m in sizes:
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise HaloError(f"fleet sizes must be positive integers, got {sizes!r}")
    return tuple(int(m) for m in sizes)


def sample_batch(
    rng: np.random.Generator,
    batch: int,
    num_tasks: int,
    num_robots: int,
    curriculum: Curriculum,
    step: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw ``batch`` training instances: tasks (B, N, 2), starts (B, M, 2), ends (B, M, 2).

    Tasks are uniform in the unit square; robots start at their depots (offline). ``M`` is
    ``num_robots``, or drawn from ``curriculum.fleet_sizes`` when it has any.
    """
    if curriculum.fleet_sizes:
        num_robots = curriculum.fleet_sizes[int(rng.integers(len(curriculum.fleet_sizes)))]
    tasks = rng.random((batch, num_tasks, 2))
    multi = rng.random(batch) < curriculum.multi_share(step)
    single = 0.5 + (rng.random((batch, 1, 2)) - 0.5) * curriculum.start_spread
    if curriculum.single_random > 0:  # no extra draws otherwise: default batches unchanged
        spread = rng.random(batch) < curriculum.single_random
        anywhere = 0.5 + (rng.random((batch, 1, 2)) - 0.5) * curriculum.spread(step)
        single = np.where(spread[:, None, None], anywhere, single)
    own = 0.5 + (rng.random((batch, num_robots, 2)) - 0.5) * curriculum.spread(step)
    depots = np.where(multi[:, None, None], own, np.repeat(single, num_robots, 1))
    return tasks, depots, depots.copy()
