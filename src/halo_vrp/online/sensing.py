"""Sensing: what robots see of tasks and of each other, and how news is counted.

The ``Sensing`` part of ``halo_vrp.online.world.World``. It reads the world's
positions, task status and standing orders, and updates the fleet's knowledge: ``known``,
``known_done``, ``done_t``, ``coverage``, ``known_crashed``, ``crash_t``, ``sweep_start`` and
the ``news`` and ``taken`` counters.
"""

from __future__ import annotations

from itertools import chain

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.online.motion import EPS
from halo_vrp.online.scenario import ACTIVE, DONE


class Sensing:
    """Sensing and news (module docstring); a part of ``World``."""

    def _init_sensing(self, m: int, n: int) -> None:
        """The fleet's knowledge of ``m`` robots and ``n`` tasks, before anyone looked."""
        self.task_tree = cKDTree(self.tasks)
        self.known = np.zeros((m, n), dtype=bool)
        self.known_done = np.zeros((m, n), dtype=bool)
        self.coverage = np.full((m, len(self.grid)), -np.inf)
        self.sweep_start = np.zeros(m)
        # what the local rule's proof reads (proof_start): done_t[i, j] bounds when task j was
        # done as far as robot i knows (its doer's time, carried by messages, else when a robot
        # saw it gone), crash_t[i] is when i last learned of a crash
        self.done_t = np.full((m, n), np.inf)
        self.crash_t = np.zeros(m)
        # robots i believes crashed: seen standing still, away from their depot, two steps running
        self.known_crashed = np.zeros((m, m), dtype=bool)
        self.last_seen = np.full((m, m), -np.inf)  # when i last saw j
        self.seen_pos = np.zeros((m, m, 2))  # where
        self.news = 0  # robots' learning events (each robot's sweep restarts with news)
        self.taken = 0  # targets a robot learned done by another robot (or found done)

    def note_news(self, i: int, t: float) -> None:
        """Robot ``i`` learned something at ``t``: its sweep restarts and the news count grows."""
        self.sweep_start[i] = t
        self.news += 1

    def sense(self, alive: np.ndarray) -> None:
        """Alive robots (shape ``(a,)``) see the tasks within ``r``: new active ones, and known
        ones now done (``_learn_done_many``); then their coverage cells.

        All (robot, task) sightings are handled at once, as flat arrays: each robot changes
        only its own rows, so this is what a loop over the robots did, news counts included.
        """
        t = self.t
        near = self.task_tree.query_ball_point(self.pos[alive], self.config.obs_radius)
        counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
        ids = np.fromiter(chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
        who = np.repeat(alive, counts)  # sightings: robot who[s] sees task ids[s]
        st = self.status[ids]
        new = (st == ACTIVE) & ~self.known[who, ids]
        self.known[who[new], ids[new]] = True
        self._news_many(np.unique(who[new]), t)
        # completions seen of tasks it knew of and did not know done
        done = (st == DONE) & self.known[who, ids] & ~self.known_done[who, ids]
        self._learn_done_many(who[done], ids[done], t)
        if self.orders is not None:
            self.sense_robots(alive)
        seen = self.grid.in_view(self.pos[alive])
        cov = self.coverage[alive]
        cov[seen] = t
        self.coverage[alive] = cov

    def _learn_done_many(self, who: np.ndarray, ids: np.ndarray, t: float) -> None:
        """Robot ``who[s]`` learns that task ``ids[s]`` is done (shape ``(s,)`` each; pairs
        distinct, not known done before).

        Each robot learning something has news; one whose current target is among what it
        learns, done by another robot, counts a target taken by others.
        """
        if len(who) == 0:
            return
        head = np.array([p[0] if p else -1 for p in self.plans], dtype=np.int64)
        hit = ids == head[who]
        self.taken += int((self.done_by[ids[hit]] != who[hit]).sum())
        self.known_done[who, ids] = True
        self.known[who, ids] = True
        self.done_t[who, ids] = t  # seen gone now (pairs not known done: no bound yet)
        self._news_many(np.unique(who), t)

    def _news_many(self, robots: np.ndarray, t: float) -> None:
        """``note_news`` for each of ``robots`` (shape ``(a,)``, distinct)."""
        self.sweep_start[robots] = t
        self.news += len(robots)

    def sense_robots(self, alive: np.ndarray) -> None:
        """Alive robots see every robot within ``r``, crashed ones included, and spot crashes.

        A robot seen at the same place on two steps running, not at its depot (nor, without
        the beacon, at the rally point), has stopped where no policy with standing orders
        stops (they wait only there): it is taken for crashed. A wrong guess costs only help it
        did not need. All (robot, robot) sightings are handled at once, as in ``sense``.
        """
        t, dt = self.t, self.config.dt
        near = self._fleet_tree().query_ball_point(self.pos[alive], self.config.obs_radius)
        counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
        js = np.fromiter(chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
        who = np.repeat(alive, counts)
        who, js = who[js != who], js[js != who]
        p = self.pos[js]
        still = (self.last_seen[who, js] >= t - dt - EPS) & (
            np.abs(self.seen_pos[who, js] - p).max(axis=1) < EPS
        )
        away = np.abs(p - self.depots[js]).max(axis=1) > EPS
        if not self.beacon and self.orders.rally is not None:  # robots wait there too
            away &= np.abs(p - self.orders.rally).max(axis=1) > EPS
        new = still & away & ~self.known_crashed[who, js]
        self.known_crashed[who[new], js[new]] = True
        self.crash_t[who[new]] = t
        self._news_many(np.unique(who[new]), t)
        self.last_seen[who, js] = t
        self.seen_pos[who, js] = p
