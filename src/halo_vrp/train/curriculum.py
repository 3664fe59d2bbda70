"""The depot-spread curriculum of SPEC section 3, and the training batches it draws.

Training starts with single-depot instances, the depot at the centre with a near-zero spread.
With progress ``p = min(1, step / ramp_steps)`` the share of multi-depot instances grows to
``p * final_multi`` and their depots spread from the centre to the whole square::

    depot = 0.5 + (U - 0.5) * s(p),   U ~ uniform[0, 1]^2,   s(p) = s_0 + (1 - s_0) p

so at the end half of the instances (``final_multi = 0.5``) give every robot its own uniform
depot and the other half keep one (jittered by ``s_0``) centre depot.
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
    enabled
        ``False``: every instance is a centre-depot instance (no curriculum).
    """

    ramp_steps: int = 1000
    start_spread: float = 0.01
    final_multi: float = 0.5
    enabled: bool = True

    def __post_init__(self) -> None:
        if self.ramp_steps < 0:
            raise HaloError(f"ramp_steps must be non-negative, got {self.ramp_steps}")
        if not (0 <= self.start_spread <= 1 and 0 <= self.final_multi <= 1):
            raise HaloError("start_spread and final_multi must lie in [0, 1]")

    def progress(self, step: int) -> float:
        return 1.0 if self.ramp_steps == 0 else min(1.0, step / self.ramp_steps)

    def spread(self, step: int) -> float:
        return self.start_spread + (1 - self.start_spread) * self.progress(step)

    def multi_share(self, step: int) -> float:
        return self.final_multi * self.progress(step) if self.enabled else 0.0


def sample_batch(
    rng: np.random.Generator,
    batch: int,
    num_tasks: int,
    num_robots: int,
    curriculum: Curriculum,
    step: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw ``batch`` training instances: tasks (B, N, 2), starts (B, M, 2), ends (B, M, 2).

    Tasks are uniform in the unit square; robots start at their depots (offline).
    """
    tasks = rng.random((batch, num_tasks, 2))
    if not curriculum.enabled:
        depots = np.full((batch, num_robots, 2), 0.5)
        return tasks, depots, depots.copy()
    multi = rng.random(batch) < curriculum.multi_share(step)
    single = 0.5 + (rng.random((batch, 1, 2)) - 0.5) * curriculum.start_spread
    own = 0.5 + (rng.random((batch, num_robots, 2)) - 0.5) * curriculum.spread(step)
    depots = np.where(multi[:, None, None], own, np.repeat(single, num_robots, 1))
    return tasks, depots, depots.copy()
