"""What robots know: tasks seen and heard of, completions, coverage, crashes and claims.

``Knowledge`` holds one row per robot of the fleet and every way a row changes: by what its
robot senses (``see_tasks``, ``see_robots``, ``see_cells``), by its own arrivals (``did``) and
by the messages it receives (``merge``). Every merge is order-free (union, earliest, latest,
greatest), so a row's content after a step's messages does not depend on their order; that is
what lets the simulator merge a step's messages in one batch and a robot merge them as they
come. A robot process keeps the rows of its own robots, and each remote sender's row holds
the last message it sent.
"""

from __future__ import annotations

import math
from itertools import chain

import numpy as np

from halo_vrp.kernels import kernel
from halo_vrp.online.config import ACTIVE, DONE, EPS
from halo_vrp.online.forks import fork


class CoverageGrid:
    """Square cells of side at most ``r / 2`` over the unit square.

    A cell counts as observed only when the whole cell lies within ``obs_radius`` of the robot (its
    farthest corner does), so a finished sweep means every point of the square was in view at
    some moment of it.

    Attributes
    ----------
    centres
        Shape ``(C, 2)``, ``C = G * G``.
    """

    def __init__(self, obs_radius: float) -> None:
        self.side = max(1, math.ceil(2.0 / obs_radius))
        self.cell = 1.0 / self.side
        ticks = (np.arange(self.side) + 0.5) * self.cell
        gx, gy = np.meshgrid(ticks, ticks, indexing="ij")
        self.centres = np.stack([gx.ravel(), gy.ravel()], axis=1)
        self.radius = obs_radius

    def __len__(self) -> int:
        return len(self.centres)

    def in_view(self, positions: np.ndarray) -> np.ndarray:
        """Shape ``(M, C)``, bool: cells wholly within ``obs_radius`` of each position (shape
        ``(M, 2)``)."""
        gap = np.abs(positions[:, None, :] - self.centres[None]) + 0.5 * self.cell
        return (gap**2).sum(-1) <= self.radius**2

    def nearest(self, position: np.ndarray, candidates: np.ndarray) -> np.ndarray | None:
        """Centre of the nearest cell among ``candidates`` (shape ``(C,)``, bool), or ``None``."""
        idx = np.flatnonzero(candidates)
        if len(idx) == 0:
            return None
        d = ((self.centres[idx] - position) ** 2).sum(-1)
        return self.centres[idx[int(np.argmin(d))]]


# the rows a message carries, in the order ``_exchange`` takes them
CARRIED = ("known", "known_done", "coverage", "known_crashed", "claim_by", "claim_t", "done_t")


@kernel(
    signature="i8[::1](i8[::1], i8[::1], b1[:, ::1], b1[:, ::1], f8[:, ::1], b1[:, ::1], "
    "i8[:, ::1], f8[:, ::1], f8[:, ::1], b1[:, ::1], b1[:, ::1], f8[:, ::1], b1[:, ::1], "
    "i8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8)"
)
def _exchange(
    row, dst, s_known, s_done, s_cov, s_crashed, s_claim_by, s_claim_t, s_done_t,
    known, known_done, coverage, crashed, claim_by, claim_t, done_t, crash_t, now,
):  # fmt: skip
    """Deliver the messages ``e`` to robot ``dst[e]`` (shape ``(E,)``) in order, in place.

    ``s_*[row[e]]`` is the sender's row as it was before the exchange (``s_*`` of shape ``(S,
    N)``, ``(S, C)`` or ``(S, M)``, one row per sender, in ``CARRIED`` order); ``known`` ...
    ``crash_t`` the rows they merge into (``Knowledge``); ``now`` the time. Returns each
    robot's count of news (shape ``(M,)``: messages that taught it tasks, completions or
    crashes).

    Compiled because a large fleet exchanges hundreds of messages a step, each touching rows of
    ``N`` entries, and the Python loop over them was a quarter of a run.
    """
    n = s_known.shape[1]
    news = np.zeros(known.shape[0], dtype=np.int64)
    for e in range(len(dst)):
        d, k = dst[e], row[e]
        new = False
        for j in range(n):
            if s_known[k, j] and not known[d, j]:
                known[d, j] = True
                new = True
        news[d] += new
        # the completions it learns, and the bounds on when
        new = False
        for j in range(n):
            if s_done[k, j]:
                if not known_done[d, j]:
                    new = True
                    known_done[d, j] = True
                    known[d, j] = True
                done_t[d, j] = min(done_t[d, j], s_done_t[k, j])
        news[d] += new
        for c in range(s_cov.shape[1]):
            if s_cov[k, c] > coverage[d, c]:
                coverage[d, c] = s_cov[k, c]
        new = False
        for j in range(s_crashed.shape[1]):
            if s_crashed[k, j] and not crashed[d, j]:
                crashed[d, j] = True
                new = True
                crash_t[d] = now
        news[d] += new
        # the greater plan version (time made, robot id) wins, whatever the order of delivery
        for j in range(n):
            tk, td = s_claim_t[k, j], claim_t[d, j]
            if tk > td or (tk == td and s_claim_by[k, j] > claim_by[d, j]):
                claim_by[d, j] = s_claim_by[k, j]
                claim_t[d, j] = tk
    return news


class Knowledge:
    """What each of ``m`` robots knows of ``n`` tasks and ``cells`` coverage cells.

    Attributes (row ``i`` is robot ``i``'s)
    ----------
    known, known_done
        Shape ``(M, N)``, bool: tasks it knows of (seen, heard of, or done), and knows done.
    done_t
        Shape ``(M, N)``: a bound on when each task it knows done was done (its doer's time,
        carried by messages, else when it saw the task gone); ``inf`` when unknown.
    coverage
        Shape ``(M, C)``: when it last knew each cell in view (its own sightings and what
        messages told it).
    sweep_start
        Shape ``(M,)``: when its current sweep of the cells began; news restarts it.
    known_crashed
        Shape ``(M, M)``, bool: robots it believes crashed (seen standing still away from
        home, or heard of); ``crash_t`` (shape ``(M,)``) when it last learned of a crash.
    last_seen, seen_pos
        Shape ``(M, M)`` and ``(M, M, 2)``: when and where it last saw each robot.
    claim_by, claim_t
        Shape ``(M, N)``: the robot whose plan last held each task as far as it knows, and
        when that plan was made (``-1`` and ``-inf``: none). Of two claims the greater
        version (time, robot id) wins.
    news
        Learning events so far (a robot learning something in one way at one moment); only
        whether it grew is read.
    """

    def __init__(self, m: int, n: int, cells: int) -> None:
        self.known = np.zeros((m, n), dtype=bool)
        self.known_done = np.zeros((m, n), dtype=bool)
        self.done_t = np.full((m, n), np.inf)
        self.coverage = np.full((m, cells), -np.inf)
        self.sweep_start = np.zeros(m)
        self.known_crashed = np.zeros((m, m), dtype=bool)
        self.crash_t = np.zeros(m)
        self.last_seen = np.full((m, m), -np.inf)
        self.seen_pos = np.zeros((m, m, 2))
        self.claim_by = np.full((m, n), -1, dtype=np.int64)
        self.claim_t = np.full((m, n), -np.inf)
        self.news = 0

    def fork(self) -> Knowledge:
        """An independent copy."""
        return fork(self)

    def note_news(self, robots: np.ndarray | int, t: float) -> None:
        """Robots (distinct) learned something at ``t``: their sweeps restart, news grows."""
        self.sweep_start[robots] = t
        self.news += int(np.size(robots))

    def see_tasks(self, who: np.ndarray, ids: np.ndarray, status: np.ndarray, t: float) -> None:
        """Robot ``who[s]`` sees task ``ids[s]`` in state ``status[s]`` (``ACTIVE`` or
        ``DONE``; shape ``(s,)`` each, pairs distinct): new active tasks, and known ones
        found done. All sightings at once, as flat arrays: each robot changes only its row.
        """
        new = (status == ACTIVE) & ~self.known[who, ids]
        self.known[who[new], ids[new]] = True
        self.note_news(np.unique(who[new]), t)
        # completions seen of tasks it knew of and did not know done
        done = (status == DONE) & self.known[who, ids] & ~self.known_done[who, ids]
        who, ids = who[done], ids[done]
        if len(who):
            self.known_done[who, ids] = True
            self.done_t[who, ids] = t  # seen gone now (pairs not known done: no bound yet)
            self.note_news(np.unique(who), t)

    def see_robots(
        self,
        who: np.ndarray,
        js: np.ndarray,
        positions: np.ndarray,
        t: float,
        dt: float,
        resting: list[np.ndarray],
        spot_crashes: bool,
    ) -> None:
        """Robot ``who[s]`` sees robot ``js[s]`` at ``positions[s]`` (shape ``(s,)``,
        ``(s, 2)``; ``js != who``).

        With ``spot_crashes``, a robot seen at the same place on two steps running and away
        from every place in ``resting`` (shape ``(s, 2)`` each: where the seen robot may
        wait) has stopped where no policy with standing orders stops: it is taken for
        crashed. A wrong guess costs only help it did not need.
        """
        if spot_crashes:
            still = (self.last_seen[who, js] >= t - dt - EPS) & (
                np.abs(self.seen_pos[who, js] - positions).max(axis=1) < EPS
            )
            away = np.ones(len(js), dtype=bool)
            for place in resting:
                away &= np.abs(positions - place).max(axis=1) > EPS
            new = still & away & ~self.known_crashed[who, js]
            self.known_crashed[who[new], js[new]] = True
            self.crash_t[who[new]] = t
            self.note_news(np.unique(who[new]), t)
        self.last_seen[who, js] = t
        self.seen_pos[who, js] = positions

    def see_cells(self, robots: np.ndarray, in_view: np.ndarray, t: float) -> None:
        """Robots (shape ``(a,)``) see the cells ``in_view`` (shape ``(a, C)``) at ``t``."""
        cov = self.coverage[robots]
        cov[in_view] = t
        self.coverage[robots] = cov

    def did(self, i: int, j: int, t: float) -> None:
        """Robot ``i`` reached task ``j`` at ``t`` (first or not): it knows the task done."""
        self.known_done[i, j] = True
        self.done_t[i, j] = min(self.done_t[i, j], t)
        self.note_news(i, t)

    def merge(
        self, src: np.ndarray, dst: np.ndarray, t: float, positions: np.ndarray, comm_radius: float
    ) -> None:
        """Message ``e`` takes what robot ``src[e]`` knew before the exchange to ``dst[e]``
        (shape ``(E,)`` each); ``positions`` (shape ``(M, 2)``): where the robots were,
        ``comm_radius`` the radio's range.

        The result is what merging the messages one by one gives, in any order. Groups in
        which everyone heard everyone pool what they knew (``_pool``); the other messages carry
        their senders' rows from before.
        """
        groups, within = _cliques(src, dst, positions, comm_radius)
        src, dst = src[~within], dst[~within]
        senders, row = np.unique(src, return_inverse=True)  # one copy of each sender's rows
        rows = [getattr(self, name)[senders] for name in CARRIED]
        for members in groups:
            self._pool(members, t)
        if len(src) == 0:
            return
        news = _exchange(
            row, dst, *rows, self.known, self.known_done, self.coverage, self.known_crashed,
            self.claim_by, self.claim_t, self.done_t, self.crash_t, t,
        )  # fmt: skip
        self.news += int(news.sum())
        self.sweep_start[news > 0] = t

    def message(self, i: int) -> tuple[np.ndarray, ...]:
        """What robot ``i`` sends: copies of its rows, in ``CARRIED`` order."""
        return tuple(getattr(self, name)[i].copy() for name in CARRIED)

    def merge_message(self, rows: tuple[np.ndarray, ...], d: int, t: float) -> None:
        """Robot ``d`` merges one message (a sender's rows, in ``CARRIED`` order) at ``t``:
        what ``merge`` does for that message alone, as a robot does on receiving it."""
        news = _exchange(
            np.zeros(1, np.int64), np.array([d], np.int64), *(r[None] for r in rows),
            self.known, self.known_done, self.coverage, self.known_crashed, self.claim_by,
            self.claim_t, self.done_t, self.crash_t, t,
        )  # fmt: skip
        self.news += int(news.sum())
        self.sweep_start[news > 0] = t

    def _pool(self, members: np.ndarray, t: float) -> None:
        """Every member of a group where everyone heard everyone learns what any knew.

        What ``_exchange`` makes of the group's messages, message by message, is the same
        for every member: the union of their tasks, completions and crashes, the earliest
        bound on each completion, the latest coverage and the greatest claim. Computed once
        for the group instead of once per message: robots waiting together at the rally
        point exchanged hundreds of messages a step, each over every task.
        """
        known, done = self.known[members], self.known_done[members]
        crashed = self.known_crashed[members]
        all_known, all_done = known.any(axis=0), done.any(axis=0)
        all_crashed = crashed.any(axis=0)
        done_t = self.done_t[members]
        bound = np.where(done, done_t, np.inf).min(axis=0)
        claim_t, claim_by = self.claim_t[members], self.claim_by[members]
        latest = claim_t.max(axis=0)
        by = np.where(claim_t == latest, claim_by, -1).max(axis=0)
        learns_task = (all_known & ~known).any(axis=1)
        learns_done = (all_done & ~done).any(axis=1)
        learns_crash = (all_crashed & ~crashed).any(axis=1)
        self.known[members] = all_known | all_done
        self.known_done[members] = all_done
        self.done_t[members] = np.minimum(done_t, bound)
        self.coverage[members] = self.coverage[members].max(axis=0)
        self.known_crashed[members] = all_crashed
        self.crash_t[members[learns_crash]] = t
        self.claim_t[members] = latest
        self.claim_by[members] = by
        # one count per kind of news, not per message: only whether a robot learned anything
        # is read (the idle test, the sweep's restart), and that is the same
        news = learns_task.astype(np.int64) + learns_done + learns_crash
        self.news += int(news.sum())
        self.sweep_start[members[news > 0]] = t

    def proof_start(self, i: int, hidden: int) -> float:
        """Since when robot ``i``'s coverage must show no task for it to know none is left.

        A task appears only at the start or at one of the first ``hidden`` completions (the
        mission's hidden count, known to robots as ``N`` is): it was visible in any cell seen
        after it appeared, until done. So the proof runs from the last time a task may have
        appeared as far as ``i`` knows: with ``hidden`` known completions whose bounds are at
        most ``b``, the last of those completions happened by ``b``; with fewer, the latest
        known completion (later ones are unknown to it, and the rule is a best effort there). A
        crash it learned of restarts the proof (a crashed robot's tasks may be anywhere).
        """
        start = float(self.crash_t[i])
        if hidden == 0:
            return start
        bounds = self.done_t[i, self.known_done[i]]
        if len(bounds) == 0:
            return start
        if len(bounds) >= hidden:
            return max(start, float(np.partition(bounds, hidden - 1)[hidden - 1]))
        return max(start, float(bounds.max()))


def _cliques(
    src: np.ndarray, dst: np.ndarray, positions: np.ndarray, comm_radius: float
) -> tuple[list[np.ndarray], np.ndarray]:
    """Groups of three or more robots in which every robot's message reached every other
    (robot ids ascending), and which messages are within one (shape ``(E,)``, bool).

    A group is the robots of one square cell of diagonal just under ``comm_radius`` (all within
    radio range of each other) whose messages among them all arrived: the robots waiting
    together at the rally point.
    """
    side = 0.99 * comm_radius / np.sqrt(2.0)
    cells = np.floor(positions / side).astype(np.int64)
    cells -= cells.min(axis=0)
    cell = cells[:, 0] * (cells[:, 1].max() + 1) + cells[:, 1]  # (M,)
    within = cell[src] == cell[dst]
    robots = np.unique(np.concatenate([src, dst]))
    ids, size = np.unique(cell[robots], return_counts=True)
    sent = np.zeros(len(ids), dtype=np.int64)
    np.add.at(sent, np.searchsorted(ids, cell[src[within]]), 1)
    whole = ids[(size >= 3) & (sent == size * (size - 1))]  # distinct ordered pairs: all
    within &= np.isin(cell[src], whole)
    return [robots[cell[robots] == c] for c in whole.tolist()], within


def sightings(near: list[list[int]], robots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat ``(who, what)`` pairs (shape ``(s,)`` each) of ``near[a]``, the ids robot
    ``robots[a]`` sees (a KD-tree's ball query)."""
    counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
    what = np.fromiter(chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
    return np.repeat(robots, counts), what
