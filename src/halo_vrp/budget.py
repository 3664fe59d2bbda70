"""A search's budget: a deadline on the wall clock, or a number of search steps.

One ``Budget`` is made when a solve starts and handed to every part of it (the start, the
polish, OR-Tools' search), so that they all read one deadline: no part starts a clock of its
own. A budget of steps has no clock at all, and the answer then depends on the seed alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from halo_vrp.errors import HaloError


@dataclass(frozen=True)
class Budget:
    """When a search stops: ``Budget.seconds(s)``, ``Budget.steps(k)``, or both (whichever
    comes first).

    Attributes
    ----------
    deadline
        ``time.perf_counter()`` at which the time is up; ``None``: no clock.
    iterations
        Search steps (the polish's ruin-and-recreate steps); ``None``: until the deadline.
    """

    deadline: float | None = None
    iterations: int | None = None

    def __post_init__(self) -> None:
        if self.deadline is None and self.iterations is None:
            raise HaloError("a budget is a deadline, a number of steps, or both")
        if self.iterations is not None and self.iterations < 0:
            raise HaloError(f"iterations must be non-negative, got {self.iterations}")

    @classmethod
    def seconds(cls, seconds: float) -> Budget:
        """``seconds`` of wall time from now."""
        if not 0 < seconds < float("inf"):
            raise HaloError(f"time limit must be positive and finite, got {seconds}")
        return cls(deadline=time.perf_counter() + seconds)

    @classmethod
    def steps(cls, iterations: int) -> Budget:
        """``iterations`` search steps, no clock."""
        return cls(iterations=int(iterations))

    @property
    def timed(self) -> bool:
        """Whether the budget is a deadline."""
        return self.deadline is not None

    def left(self) -> float | None:
        """Seconds left before the deadline (at least 0); ``None`` for a budget of steps."""
        return None if self.deadline is None else max(0.0, self.deadline - time.perf_counter())
