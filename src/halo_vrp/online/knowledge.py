"""The coverage grid robots explore over and share."""

from __future__ import annotations

import math

import numpy as np


class CoverageGrid:
    """Square cells of side at most ``r / 2`` over the unit square.

    A cell counts as observed only when the whole cell lies within ``r`` of the robot (its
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
        """Shape ``(M, C)``, bool: cells wholly within ``r`` of each position (shape ``(M, 2)``)."""
        gap = np.abs(positions[:, None, :] - self.centres[None]) + 0.5 * self.cell
        return (gap**2).sum(-1) <= self.radius**2

    def nearest(self, position: np.ndarray, candidates: np.ndarray) -> np.ndarray | None:
        """Centre of the nearest cell among ``candidates`` (shape ``(C,)``, bool), or ``None``."""
        idx = np.flatnonzero(candidates)
        if len(idx) == 0:
            return None
        d = ((self.centres[idx] - position) ** 2).sum(-1)
        return self.centres[idx[int(np.argmin(d))]]
