"""The random draws of a mission, and the states a task goes through."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from halo_vrp.online.config import SimConfig


@dataclass(frozen=True)
class Scenario:
    """The random draws of a mission, shared by both endings.

    Attributes
    ----------
    depots
        Shape ``(M, 2)``: robot ``i`` starts and ends at ``depots[i]``.
    tasks
        Shape ``(N, 2)``: the first ``config.num_initial`` are active at ``t = 0``; the others
        appear in index order, one per completion.
    crash_times
        Shape ``(M,)``: when each robot crashes, ``inf`` for robots that never do.
    """

    depots: np.ndarray
    tasks: np.ndarray
    crash_times: np.ndarray

    @classmethod
    def sample(cls, config: SimConfig) -> Scenario:
        """Depots, then tasks, then crashing robots and times, from ``config.seed``."""
        rng = np.random.default_rng(config.seed)
        depots = rng.random((config.num_robots, 2))
        tasks = rng.random((config.num_tasks, 2))
        crash = np.full(config.num_robots, np.inf)
        who = rng.choice(config.num_robots, size=config.num_crashing, replace=False)
        if config.crash_time is None:
            crash[who] = rng.uniform(0.0, 0.5 * config.reference_horizon, size=len(who))
        else:
            crash[who] = config.crash_time
        return cls(depots, tasks, crash)
