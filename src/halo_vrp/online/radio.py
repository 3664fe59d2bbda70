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
        # everyone sends what it knew before the exchange: the result is order-free. One copy
        # of each sender's rows, however many robots it reaches
        senders, row = np.unique(src, return_inverse=True)
        news, taken = _exchange(
            row,
            dst,
            self.known[senders],
            self.known_done[senders],
            self.coverage[senders],
            self.known_crashed[senders],
            self.claim_by[senders],
            self.claim_t[senders],
            self.done_t[senders],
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
        plans = {s: tuple(self.plans[s]) for s in senders.tolist()}
        for s, d in zip(src.tolist(), dst.tolist(), strict=True):
            heard[d].append(s)
            self.sent_plans[(s, d)] = plans[s]
