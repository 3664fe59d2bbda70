"""What one online run reports, and its trace."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Trace:
    """Enough of a run for anyone to re-check it.

    Attributes
    ----------
    tasks
        Shape ``(N, 2)``: task positions, hidden ones included.
    depots
        Shape ``(M, 2)``.
    waypoints
        ``waypoints[i]``: robot ``i``'s ``(t, x, y)`` at the start, at every change of direction
        or speed, and at the end; it moves in straight lines at constant speed between them.
    completions
        ``(task, robot, t, x, y)`` for every task done, in time order.
    frames
        Optional snapshots of what the fleet knew and planned, in time order, each
        ``{"t": float, "known": [task ids known to at least one robot], "plans": [[task ids]
        per robot]}`` (see ``record_frame``); ``None`` when the run did not record them.
        They hold between their time and the next one's.
    """

    tasks: np.ndarray
    depots: np.ndarray
    waypoints: list[list[tuple[float, float, float]]]
    completions: list[tuple[int, int, float, float, float]]
    frames: list[dict] | None = None

    def to_dict(self) -> dict:
        out = {
            "tasks": self.tasks.tolist(),
            "depots": self.depots.tolist(),
            "waypoints": [[list(p) for p in w] for w in self.waypoints],
            "completions": [list(c) for c in self.completions],
        }
        if self.frames is not None:
            out["frames"] = self.frames
        return out


def record_frame(
    frames: list[dict] | None, t: float, known: np.ndarray, plans: Sequence[Sequence[int]]
) -> None:
    """Append one ``Trace.frames`` snapshot to ``frames``, if anything changed.

    Parameters
    ----------
    frames
        The list being built; nothing happens when ``None`` (a run without a trace).
    t
        The time of the snapshot.
    known
        Shape ``(M, N)`` booleans: which tasks each robot knows (done ones included).
    plans
        Each robot's planned task ids, in order.

    Notes
    -----
    A snapshot equal to the last one (same known set, same plans) is skipped, so recording at
    every step costs only as many frames as there are changes, and loses nothing.
    """
    if frames is None:
        return
    snap = {
        "t": float(t),
        "known": np.flatnonzero(np.asarray(known).any(axis=0)).tolist(),
        "plans": [[int(j) for j in p] for p in plans],
    }
    if frames and frames[-1]["known"] == snap["known"] and frames[-1]["plans"] == snap["plans"]:
        return
    frames.append(snap)


def _clean(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


@dataclass
class Outcome:
    """What one world measured; ``halo_vrp.online.simulator`` turns two into a result."""

    end_time: float
    completion_time: float
    status: str
    tasks_completed: int
    distance: np.ndarray
    replan_ms: list[float]
    messages: int
    messages_delivered: int
    duplicate_arrivals: int
    targets_taken_by_others: int
    waypoints: list[list[tuple[float, float, float]]] | None
    completions: list[tuple[int, int, float, float, float]] = field(default_factory=list)
    frames: list[dict] | None = None


@dataclass(frozen=True)
class SimResult:
    """The measures of one online run; times in distance units.

    Attributes
    ----------
    makespan
        With the beacon: the last alive robot home (``nan`` when that world did not finish).
    makespan_local
        Without it: every task done and every alive robot home by the local rule.
    completion_time, completion_time_local
        The last task done, in the beacon world and in the local-rule world.
    tasks_total, tasks_completed
        ``N`` and the tasks done in the reported world (``config.beacon`` picks it).
    complete
        Whether both worlds did every task and finished.
    status, status_local
        ``"ok"``, ``"incomplete"`` (everyone home, tasks left) or ``"max_time"``.
    replan_ms_mean, replan_ms_p95, replans
        Wall time of one policy call (one robot, one replan) and the number of calls.
    messages, messages_delivered
        Directed messages sent, and those not lost.
    duplicate_arrivals
        Arrivals at a task someone else had done earlier in the same step.
    targets_taken_by_others
        Times a robot learned (by seeing, hearing or arriving) that its current target was done
        by another robot.
    distance
        Shape ``(M,)``: distance travelled by each robot.
    """

    makespan: float
    makespan_local: float
    completion_time: float
    completion_time_local: float
    tasks_total: int
    tasks_completed: int
    complete: bool
    status: str
    status_local: str
    replan_ms_mean: float
    replan_ms_p95: float
    replans: int
    messages: int
    messages_delivered: int
    duplicate_arrivals: int
    targets_taken_by_others: int
    distance: np.ndarray
    trace: Trace | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        """The JSON of ``halo simulate`` (non-finite times as ``null``)."""
        out = {k: v for k, v in asdict(self).items() if k not in ("trace", "distance")}
        for k, v in out.items():
            if isinstance(v, float):
                out[k] = _clean(v)
        out["distance"] = [float(d) for d in self.distance]
        return out

    def write_trace(self, path: str | Path) -> None:
        """Write the trace as JSON; the run must have been made with ``trace=True``."""
        if self.trace is None:
            from halo_vrp.errors import HaloError

            raise HaloError("this result has no trace: simulate with trace=True")
        Path(path).write_text(json.dumps(self.trace.to_dict()))
