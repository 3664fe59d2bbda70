"""The mission's end: the beacon, or the local rule by which a robot knows it may go home.

The ``MissionEnd`` part of ``halo_vrp.online.world.World``; the rules of the two
endings are in ``halo_vrp.online.world``.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.online.motion import EPS, cut_track, extend_track, track_length
from halo_vrp.online.result import Outcome


class MissionEnd:
    """Going home, the local rule's proof and the world's outcome (module docstring)."""

    def _init_ending(self, m: int) -> None:
        """No robot of ``m`` on its way home yet."""
        self.going_home = np.zeros(m, dtype=bool)
        self.at_home = np.zeros(m, dtype=bool)
        self.home_time = np.zeros(m)
        # set when the endings first part: a robot goes home by the local rule, or waits at the
        # rally point where the beacon world's robot would wait at its depot (StandingOrders);
        # until then both worlds agree
        self.endings_parted = False
        self._news_before, self._idle_steps = 0, 0  # news at the step's start; steps idle at home

    def _idle(self, i: int) -> None:
        """Robot ``i`` knows no outstanding task: it drops its plan, and by the local rule goes
        home when it knows the mission over; else it explores (a finished sweep restarts)."""
        self.plans[i] = []
        self.planned_for[i] = False
        swept = bool((self.coverage[i] >= self.sweep_start[i]).all())
        if not self.beacon and (
            self.known_done[i].sum() == self.config.num_tasks
            or (self.coverage[i] >= self.proof_start(i)).all()
        ):
            self.going_home[i] = True
            self.endings_parted = True
        else:
            self._leave_home(i)
            if swept:
                self.sweep_start[i] = self.t

    def proof_start(self, i: int) -> float:
        """Since when robot ``i``'s coverage must show no task for it to know none is left.

        A task appears only at the start or at one of the first ``H`` completions (``H`` the
        mission's hidden count, known to robots as ``N`` is): it was visible in any cell seen
        after it appeared, until done. So the proof runs from the last time a task may have
        appeared as far as ``i`` knows: with ``H`` known completions whose bounds are at most
        ``b``, the ``H``-th completion happened by ``b``; with fewer, the latest known
        completion (later ones are unknown to it, and the rule is a best effort there). A crash
        it learned of restarts the proof (a crashed robot's tasks may be anywhere).
        """
        hidden = self.config.num_tasks - self.config.num_initial
        start = float(self.crash_t[i])
        if hidden == 0:
            return start
        bounds = self.done_t[i, self.known_done[i]]
        if len(bounds) == 0:
            return start
        if len(bounds) >= hidden:
            return max(start, float(np.partition(bounds, hidden - 1)[hidden - 1]))
        return max(start, float(bounds.max()))

    def _leave_home(self, i: int) -> None:
        self.going_home[i] = False
        self.at_home[i] = False

    def _test_end(self) -> Outcome | None:
        """After the clock moved: the local rule's end, or the safety stop (module docstring)."""
        if not self.beacon:
            survivors = np.flatnonzero(self.alive & (self.crash_times > self.t))
            if not self.at_home[survivors].all():
                self._idle_steps = 0
            elif self.completed == self.config.num_tasks:
                end = max(self.last_completion, float(self.home_time[survivors].max()))
                return self._outcome(end, "ok")
            else:
                # every survivor home with tasks left: give up after two steps learning nothing
                idle = self.news == self._news_before
                self._idle_steps = self._idle_steps + 1 if idle else 0
                if self._idle_steps >= 2:
                    return self._outcome(float("nan"), "incomplete")
        # the safety stop (max_time > dt: it cannot fire before the first step)
        if self.t >= self.config.max_time - EPS:
            return self._outcome(float("nan"), "max_time")
        return None

    def _beacon_end(self, steps: dict[int, list[tuple]]) -> Outcome:
        """Stop at the last completion ``t_c``; every robot alive then drives straight home."""
        tc = self.last_completion
        end = tc
        for i, pts in steps.items():
            pts = cut_track(pts, tc)
            if self.crash_times[i] > tc:
                p, home = np.array(pts[-1][1:]), self.depots[i]
                leg = float(np.hypot(*(home - p)))
                stop = min(tc + leg, self.crash_times[i])
                if stop - tc > EPS:
                    s = (stop - tc) / leg
                    q = p + s * (home - p)
                    pts = [*pts, (stop, float(q[0]), float(q[1]))]
                if self.crash_times[i] > tc + leg:
                    end = max(end, tc + leg)
            self.distance[i] += track_length(pts)
            if self.trace:
                extend_track(self.waypoints[i], pts)
        return self._outcome(end, "ok")

    def _outcome(self, end: float, status: str) -> Outcome:
        return Outcome(
            end_time=end,
            completion_time=self.last_completion
            if self.completed == self.config.num_tasks
            else float("nan"),
            status=status,
            tasks_completed=self.completed,
            distance=self.distance.copy(),
            replan_ms=self.replan_ms,
            messages=self.messages,
            messages_delivered=self.delivered,
            duplicate_arrivals=self.duplicates,
            targets_taken_by_others=self.taken,
            waypoints=self.waypoints,
            completions=self.completions,
            frames=self.frames,
        )
