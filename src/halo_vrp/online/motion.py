"""Motion and exploration: robots travel their plans, explore, wait, and arrive at tasks.

The ``Motion`` part of ``halo_vrp.online.world.World``. Each step a robot spends
``dt`` of travel along its plan, then toward its exploration cell or home. Motion inside a step
is continuous, and arrivals are resolved in time order: the first arrival does the task (and a
hidden task appears), a later one is a duplicate arrival. Robot tracks are time-stamped
polylines ``[(t, x, y), ...]``.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.online.scenario import ACTIVE, DONE

EPS = 1e-12  # tolerance on times and positions


def extend_track(track: list[tuple[float, float, float]], points: list[tuple[float, float, float]]):
    """Append ``points`` (whose first point is ``track[-1]``), merging equal-velocity legs."""
    for p in points[1:]:
        if len(track) >= 2:
            (t0, x0, y0), (t1, x1, y1) = track[-2], track[-1]
            d01, d12 = t1 - t0, p[0] - t1
            if d01 > EPS and d12 > EPS:
                v = ((x1 - x0) / d01, (y1 - y0) / d01)
                w = ((p[1] - x1) / d12, (p[2] - y1) / d12)
                if abs(v[0] - w[0]) < 1e-9 and abs(v[1] - w[1]) < 1e-9:
                    track[-1] = p
                    continue
        if p[0] - track[-1][0] > EPS or p[1:] != track[-1][1:]:
            track.append(p)


def cut_track(
    points: list[tuple[float, float, float]], t: float
) -> list[tuple[float, float, float]]:
    """The polyline ``points`` (time-stamped, increasing) up to time ``t``, ending exactly there."""
    out = [points[0]]
    for a, b in zip(points, points[1:], strict=False):
        if b[0] <= t:
            out.append(b)
            continue
        if b[0] - a[0] > EPS:
            s = (t - a[0]) / (b[0] - a[0])
            out.append((t, a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2])))
        break
    if out[-1][0] < t:
        out.append((t, out[-1][1], out[-1][2]))
    return out


def track_length(points: list[tuple[float, float, float]]) -> float:
    """Length of the polyline ``points`` (time-stamped ``(t, x, y)``)."""
    return float(
        sum(np.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(points, points[1:], strict=False))
    )


class Motion:
    """Travel, exploration and arrivals (module docstring); a part of the world."""

    def _init_motion(self, m: int, trace: bool) -> None:
        """``m`` robots at their depots with no plan; ``trace``: record tracks and completions."""
        self.pos = self.depots.copy()
        self.plans: list[list[int]] = [[] for _ in range(m)]
        self.distance = np.zeros(m)
        self.duplicates = 0
        self.trace = trace
        self.waypoints = [[(0.0, float(x), float(y))] for x, y in self.pos] if trace else None
        self.completions: list[tuple[int, int, float, float, float]] = []

    def _move(self, i: int, arrivals: list[tuple[float, int, int]]) -> list[tuple]:
        """Robot ``i`` travels for one step; appends its arrivals ``(t, i, task)`` to
        ``arrivals`` and returns its track over the step."""
        t = self.t
        budget = min(self.config.dt, max(0.0, self.crash_times[i] - t))
        x, y = self.pos[i]
        points = [(t, float(x), float(y))]
        plan, k, explore = self.plans[i], 0, None
        while budget > EPS:
            if k < len(plan):
                target = self.tasks[plan[k]]
            elif self.going_home[i]:
                target = self.depots[i]
            else:
                if explore is None:
                    todo = self._todo(i, t)
                    here = np.array([x, y])
                    # nothing of its own left to explore before it may roam: wait at the depot
                    # (or, without the beacon, at the rally point)
                    explore = self._wait_at(i) if todo is None else self.grid.nearest(here, todo)
                    if explore is None:
                        break
                target = explore
            dx, dy = target[0] - x, target[1] - y
            d = float(np.hypot(dx, dy))
            if d <= budget:
                x, y, t, budget = float(target[0]), float(target[1]), t + d, budget - d
                if d > 0:
                    points.append((t, x, y))
                if k < len(plan):
                    arrivals.append((t, i, plan[k]))
                    k += 1
                    continue
                if self.going_home[i] and not self.at_home[i]:
                    self.at_home[i] = True
                    self.home_time[i] = t
                break
            x, y, t = x + dx / d * budget, y + dy / d * budget, t + budget
            points.append((t, x, y))
            budget = 0.0
        self.plans[i] = plan[k:]
        self.pos[i] = (x, y)
        return points

    def _wait_at(self, i: int) -> np.ndarray:
        """Where robot ``i`` waits with nothing of its own to explore before it may roam."""
        rally = None if self.orders is None else self.orders.rally
        if self.beacon or rally is None:
            return self.depots[i]
        self.endings_parted = True  # the beacon world's robot waits at its depot
        return rally

    def _todo(self, i: int, t: float) -> np.ndarray | None:
        """Cells robot ``i`` explores toward, shape ``(C,)`` bool; ``None``: wait (``_wait_at``).

        Those not seen since its sweep began, else those not in view now (it keeps patrolling).
        With standing orders, its own cells first; before it may roam only its own unseen ones,
        and none left means waiting. Without the beacon, under standing orders with a rally
        point, "unseen" means not seen since the local rule's proof start (``proof_start``):
        the robot explores what it needs to know the mission over, and the endings part where
        that differs from what the beacon world's robot explores.
        """
        if self.beacon or self.orders is None or self.orders.rally is None:
            return self._explore(i, t, self.coverage[i] < self.sweep_start[i])
        local = self._explore(i, t, self.coverage[i] < self.proof_start(i))
        if not self.endings_parted:  # what the beacon world's robot explores, until they part
            todo = self._explore(i, t, self.coverage[i] < self.sweep_start[i])
            if (todo is None) != (local is None) or (todo is not None and (todo != local).any()):
                self.endings_parted = True
        return local

    def _explore(self, i: int, t: float, fresh: np.ndarray) -> np.ndarray | None:
        """``_todo`` with ``fresh`` (shape ``(C,)``) the cells not yet seen."""
        if self.orders is not None:
            # a crashed robot's cells are everyone's to explore
            own = self.orders.cells[i] | self.orders.cells[self.known_crashed[i]].any(axis=0)
            if t < self.orders.roam_after[i]:
                return fresh & own if (fresh & own).any() else None
            for todo in (fresh, self.coverage[i] < t):
                if (todo & own).any():
                    return todo & own
                if todo.any():
                    return todo
        return fresh if fresh.any() else self.coverage[i] < t

    def _resolve(self, arrivals: list[tuple[float, int, int]]) -> None:
        """Arrivals ``(t, robot, task)`` in time order: the first does the task."""
        for t, i, j in sorted(arrivals):
            if self.status[j] == ACTIVE:
                self.status[j] = DONE
                self.done_by[j] = i
                self.done_time[j] = t
                self.completed += 1
                self.last_completion = t
                self.completions.append((j, i, t, float(self.tasks[j, 0]), float(self.tasks[j, 1])))
                if self.next_hidden < self.config.num_tasks:
                    self.status[self.next_hidden] = ACTIVE
                    self.next_hidden += 1
            else:
                self.duplicates += 1
                self.taken += 1
            self.known_done[i, j] = True
            self.done_t[i, j] = min(self.done_t[i, j], t)
            self.planned_for[i, j] = False
            self._did[i] = True
            self.note_news(i, t)
