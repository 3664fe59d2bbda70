"""The radio: which robots' messages reach which, as the world emulates it.

Every ordered pair of alive robots within ``comm_radius`` is a message, lost with probability ``p``.
What a message carries and how a receiver merges it is the robot side's
(``halo_vrp.online.robot.knowledge``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from halo_vrp.online.config import SimConfig
from halo_vrp.online.forks import fork


class Radio:
    """The mission's radio: range ``comm_radius``, loss ``p`` and its own random stream.

    Attributes
    ----------
    messages, delivered
        Messages sent and delivered so far.
    """

    def __init__(self, config: SimConfig) -> None:
        self.comm_radius, self.loss = config.comm_radius, config.message_loss
        # message loss has its own stream so both endings share the scenario's draws
        self.rng = np.random.default_rng([config.seed, 1])
        self.messages = self.delivered = 0

    def deliveries(self, pos: np.ndarray, alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Senders and receivers (shape ``(E,)`` each) of this step's delivered messages among
        the alive robots (shape ``(a,)``) at ``pos`` (shape ``(M, 2)``)."""
        none = np.zeros(0, dtype=np.int64)
        if len(alive) < 2 or self.comm_radius <= 0:
            return none, none
        pairs = cKDTree(pos[alive]).query_pairs(self.comm_radius, output_type="ndarray")
        if len(pairs) == 0:
            return none, none
        src = alive[np.concatenate([pairs[:, 0], pairs[:, 1]])]
        dst = alive[np.concatenate([pairs[:, 1], pairs[:, 0]])]
        self.messages += len(src)
        keep = self.rng.random(len(src)) >= self.loss
        self.delivered += int(keep.sum())
        return src[keep], dst[keep]

    def fork(self) -> Radio:
        """A copy whose loss stream goes on from the same state."""
        return fork(self)
