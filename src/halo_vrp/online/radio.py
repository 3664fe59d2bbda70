"""The radio: messages between robots in range, and the knowledge they carry.

The ``Radio`` part of ``halo_vrp.online.world.World``. Every ordered pair of alive
robots within ``tau`` is a message, lost with probability ``p``; it carries what the sender knew
at the start of the exchange (tasks, completions and when, coverage, crashes, claims) and its
current plan, which the receiver keeps as ``sent_plans[(sender, receiver)]``.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy.spatial import cKDTree


@nb.njit(cache=True)
def _exchange(
    row, dst, s_known, s_done, s_cov, s_crashed, s_claim_by, s_claim_t, s_done_t,
    known, known_done, coverage, crashed, claim_by, claim_t, done_t, crash_t, head, done_by, now,
):  # fmt: skip
    """Deliver the messages ``e`` to robot ``dst[e]`` (shape ``(E,)``) in order, in place.

    ``s_*[row[e]]`` is the sender's row as it was before the exchange (``s_*`` of shape ``(S,
    N)``, ``(S, C)`` or ``(S, M)``, one row per sender); ``known`` ... ``claim_t`` the fleet's
    knowledge (shape ``(M, N)``, ``(M, C)``, ``(M, M)``), updated as
    ``Radio.deliver`` describes; ``s_done_t`` / ``done_t`` the bounds on when known
    tasks were done and ``crash_t`` (shape ``(M,)``) when each robot last learned of a crash
    (``World.done_t``, ``World.crash_t``); ``head`` (shape ``(M,)``) each robot's
    current target, ``-1`` for none; ``now`` the time. Returns each robot's count of news
    (shape ``(M,)``: messages that taught it tasks, completions or crashes) and the count of
    targets learned taken by others.

    Compiled because a large fleet exchanges hundreds of messages a step, each touching rows of
    ``N`` entries, and the Python loop over them was a quarter of a run. Message by message it
    does what that loop did, so the counts are the same.
    """
    n = s_known.shape[1]
    news = np.zeros(known.shape[0], dtype=np.int64)
    taken = 0
    for e in range(len(dst)):
        d, k = dst[e], row[e]
        new = False
        for j in range(n):
            if s_known[k, j] and not known[d, j]:
                known[d, j] = True
                new = True
        news[d] += new
        # the completions it learns (Sensing._learn_done_many), and the bounds on when
        new, hit = False, False
        for j in range(n):
            if s_done[k, j]:
                if not known_done[d, j]:
                    new = True
                    hit |= j == head[d]
                    known_done[d, j] = True
                    known[d, j] = True
                done_t[d, j] = min(done_t[d, j], s_done_t[k, j])
        if new:
            taken += hit and done_by[head[d]] != d
            news[d] += 1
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
    return news, taken


class Radio:
    """Messages and knowledge exchange (module docstring); a part of the world."""

    def _init_radio(self, m: int) -> None:
        """No message yet among ``m`` robots."""
        # message loss has its own stream so both endings share the scenario's draws
        self.msg_rng = np.random.default_rng([self.config.seed, 1])
        self.messages = self.delivered = 0
        self.sent_plans: dict[tuple[int, int], tuple] = {}  # (sender, receiver) -> plan
        self.heard: list[list[int]] = [[] for _ in range(m)]  # this step's senders, per robot

    def communicate(self, alive: np.ndarray) -> list[list[int]]:
        """Alive robots (shape ``(a,)``) exchange messages; returns, per robot (length ``M``),
        the robots whose message reached it."""
        heard: list[list[int]] = [[] for _ in range(self.config.num_robots)]
        src, dst = self._messages(alive)
        if len(src):
            self.deliver(src, dst, heard)
        return heard

    def _messages(self, alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Senders and receivers (shape ``(E,)`` each) of this step's delivered messages.

        Every ordered pair of alive robots within ``tau`` is a message; each is lost with
        probability ``p`` (the world's own stream). Counts sent and delivered messages.
        """
        none = np.zeros(0, dtype=np.int64)
        if len(alive) < 2 or self.config.comm_radius <= 0:
            return none, none
        pairs = cKDTree(self.pos[alive]).query_pairs(self.config.comm_radius, output_type="ndarray")
        if len(pairs) == 0:
            return none, none
        src = alive[np.concatenate([pairs[:, 0], pairs[:, 1]])]
        dst = alive[np.concatenate([pairs[:, 1], pairs[:, 0]])]
        self.messages += len(src)
        keep = self.msg_rng.random(len(src)) >= self.config.message_loss
        self.delivered += int(keep.sum())
        return src[keep], dst[keep]

    def deliver(self, src: np.ndarray, dst: np.ndarray, heard: list[list[int]]) -> None:
        """Message ``e`` takes what robot ``src[e]`` knew before the exchange to ``dst[e]``."""
        head = np.array([p[0] if p else -1 for p in self.plans], dtype=np.int64)
        plans = {s: tuple(self.plans[s]) for s in np.unique(src).tolist()}
        for s, d in zip(src.tolist(), dst.tolist(), strict=True):
            heard[d].append(s)
            self.sent_plans[(s, d)] = plans[s]
        # everyone sends what it knew before the exchange, and every merge (union, earliest,
        # latest, greatest) is order-free: groups in which everyone heard everyone pool what
        # they knew, and the other messages carry their senders' rows from before
        groups, within = self._cliques(src, dst)
        src, dst = src[~within], dst[~within]
        senders, row = np.unique(src, return_inverse=True)  # one copy of each sender's rows
        rows = [a[senders] for a in (self.known, self.known_done, self.coverage)]
        rows += [a[senders] for a in (self.known_crashed, self.claim_by, self.claim_t)]
        rows.append(self.done_t[senders])
        for members in groups:
            self._pool(members, head)
        if len(src) == 0:
            return
        news, taken = _exchange(
            row,
            dst,
            *rows,
            self.known,
            self.known_done,
            self.coverage,
            self.known_crashed,
            self.claim_by,
            self.claim_t,
            self.done_t,
            self.crash_t,
            head,
            self.done_by,
            self.t,
        )
        self.taken += int(taken)
        self.news += int(news.sum())
        self.sweep_start[news > 0] = self.t

    def _cliques(self, src: np.ndarray, dst: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
        """Groups of three or more robots in which every robot's message reached every other
        (robot ids ascending), and which messages are within one (shape ``(E,)``, bool).

        A group is the robots of one square cell of diagonal just under ``tau`` (all within
        radio range of each other) whose messages among them all arrived: the robots waiting
        together at the rally point.
        """
        side = 0.99 * self.config.comm_radius / np.sqrt(2.0)
        cells = np.floor(self.pos / side).astype(np.int64)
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

    def _pool(self, members: np.ndarray, head: np.ndarray) -> None:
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
        target = head[members]
        mine = target >= 0
        fresh = np.zeros(len(members), dtype=bool)
        fresh[mine] = all_done[target[mine]] & ~done[mine, target[mine]]
        self.taken += int((fresh & (self.done_by[np.maximum(target, 0)] != members)).sum())
        self.known[members] = all_known | all_done
        self.known_done[members] = all_done
        self.done_t[members] = np.minimum(done_t, bound)
        self.coverage[members] = self.coverage[members].max(axis=0)
        self.known_crashed[members] = all_crashed
        self.crash_t[members[learns_crash]] = self.t
        self.claim_t[members] = latest
        self.claim_by[members] = by
        # one count per kind of news, not per message: only whether a robot learned anything
        # is read (MissionEnd's idle test, the sweep's restart), and that is the same
        news = learns_task.astype(np.int64) + learns_done + learns_crash
        self.news += int(news.sum())
        self.sweep_start[members[news > 0]] = self.t
