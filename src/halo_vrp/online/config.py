"""The parameters of one online run, validated at construction."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from halo_vrp.errors import HaloError

# a task's state in the world: not yet appeared, outstanding, done (robots see the last two)
HIDDEN, ACTIVE, DONE = 0, 1, 2
EPS = 1e-12  # tolerance on times and positions


def _flag(default, kind: type, help: str):
    """A field the command line sets, with its kind and help (``halo_vrp.cli.args``)."""
    return field(default=default, metadata={"kind": kind, "help": help})


@dataclass(frozen=True)
class SimConfig:
    """One online, decentralised mission (see the online rules in the docs).

    Parameters
    ----------
    num_robots, num_tasks
        Fleet size ``M`` and total task count ``N`` (hidden ones included).
    hidden
        Share ``h`` in ``[0, 1)`` of tasks hidden at the start; ``N - round((1 - h) N)`` of them
        appear, one per completion, at pre-sampled uniform locations.
    comm_radius
        Robots closer than this exchange messages (the paper's ``tau``).
    obs_radius
        A robot sees the active tasks within this distance (the paper's ``r``).
    dt
        Time step. Motion inside a step is continuous, so completion times are exact; only
        sensing, messages and replanning happen on the step grid.
    message_loss
        Probability ``p`` in ``[0, 1)`` that each directed message is dropped.
    crash_fraction
        Share of robots, in ``[0, 1)``, that crash (stop for good, silent); ``round(f M)``
        robots, chosen at random, and at least one robot never crashes.
    crash_time
        When they crash. ``None`` (default): each crashing robot draws its own time uniformly in
        the first half of the reference horizon ``reference_horizon``.
    beacon
        Whether the "mission complete" beacon exists in the world whose trace and per-run
        statistics are reported (both mission ends are always simulated; see
        ``halo_vrp.online.simulator``).
    max_time
        Safety stop: a world still running at this time ends, flagged ``"max_time"``.
    seed
        All randomness (depots, tasks, crashes, message loss) comes from this seed.
    """

    num_robots: int
    num_tasks: int
    hidden: float = _flag(0.0, float, "share of the tasks hidden at the start, in [0, 1)")
    comm_radius: float = _flag(0.05, float, "robots closer than this hear each other")
    obs_radius: float = _flag(0.3, float, "a robot sees the active tasks this close")
    dt: float = 0.01
    message_loss: float = _flag(0.0, float, "chance that a message is lost, in [0, 1)")
    crash_fraction: float = _flag(0.0, float, "share of the robots that crash, in [0, 1)")
    crash_time: float | None = None
    beacon: bool = True
    max_time: float = 100.0
    seed: int = _flag(0, int, "seeds the depots, tasks, crashes and losses")

    def __post_init__(self) -> None:
        if self.num_robots < 1:
            raise HaloError(f"num_robots must be at least 1, got {self.num_robots}")
        if self.num_tasks < 1:
            raise HaloError(f"num_tasks must be at least 1, got {self.num_tasks}")
        if not 0.0 <= self.hidden < 1.0:
            raise HaloError(f"hidden must be in [0, 1), got {self.hidden}")
        if self.comm_radius < 0 or not math.isfinite(self.comm_radius):
            raise HaloError(f"comm_radius must be finite and non-negative, got {self.comm_radius}")
        if self.obs_radius <= 0 or not math.isfinite(self.obs_radius):
            raise HaloError(f"obs_radius must be finite and positive, got {self.obs_radius}")
        if not 0.0 < self.dt <= 1.0:
            raise HaloError(f"dt must be in (0, 1], got {self.dt}")
        if not 0.0 <= self.message_loss < 1.0:
            raise HaloError(f"message_loss must be in [0, 1), got {self.message_loss}")
        if not 0.0 <= self.crash_fraction < 1.0:
            raise HaloError(f"crash_fraction must be in [0, 1), got {self.crash_fraction}")
        if self.num_crashing >= self.num_robots:
            raise HaloError(
                f"crash_fraction {self.crash_fraction} would crash all {self.num_robots} robots"
            )
        if self.crash_time is not None and not (0.0 <= self.crash_time < self.max_time):
            raise HaloError(f"crash_time must be in [0, max_time), got {self.crash_time}")
        if not self.max_time > self.dt:
            raise HaloError(f"max_time must exceed dt, got {self.max_time}")

    @property
    def num_initial(self) -> int:
        """Tasks active at ``t = 0``: ``round((1 - h) N)``, at least one."""
        return max(1, round((1.0 - self.hidden) * self.num_tasks))

    @property
    def num_crashing(self) -> int:
        """Robots that crash: ``round(crash_fraction * M)``."""
        return round(self.crash_fraction * self.num_robots)

    @property
    def reference_horizon(self) -> float:
        """A rough mission length, ``1 + 0.7124 sqrt(N) / M``, used to place crash times.

        The second term is the Beardwood-Halton-Hammersley tour length of ``N`` uniform points
        split ``M`` ways; the ``1`` pays for reaching the work and coming home. At (10, 100) it
        is 1.71, about the measured own-route completion time.
        """
        return 1.0 + 0.7124 * math.sqrt(self.num_tasks) / self.num_robots
