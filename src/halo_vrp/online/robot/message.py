"""A robot's message to the robots it hears: what it knew, its plan, where it is."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Message:
    """One robot's message: what it knew before the exchange, its plan and where it is.

    Attributes
    ----------
    sender
        The robot's id.
    position
        Shape ``(2,)``.
    plan
        Shape ``(p,)``, int64: its current plan, task ids.
    rows
        Its ``Knowledge`` rows (``Knowledge.message``).
    known_xy
        Shape ``(k, 2)``: where its known tasks are (``rows[0]``'s true entries, ascending).
    """

    sender: int
    position: np.ndarray
    plan: np.ndarray
    rows: tuple[np.ndarray, ...]
    known_xy: np.ndarray
