"""Checks and lengths shared by the routers' batch interface."""

from __future__ import annotations

import numpy as np

from halo_vrp.errors import HaloError


def check_batch(
    starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate a router batch and return it as contiguous float64 and int64 arrays.

    Parameters
    ----------
    starts, ends
        Shape ``(B, 2)``.
    tasks
        Shape ``(B, n, 2)``.
    counts
        Shape ``(B,)``, each in ``[0, n]``.

    Raises
    ------
    HaloError
        On a shape mismatch or a count outside ``[0, n]``.
    """
    tasks = np.ascontiguousarray(tasks, dtype=np.float64)
    if tasks.ndim != 3 or tasks.shape[2] != 2:
        raise HaloError(f"tasks must have shape (B, n, 2), got {tasks.shape}")
    b, n = tasks.shape[:2]
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    ends = np.ascontiguousarray(ends, dtype=np.float64)
    for label, arr in (("starts", starts), ("ends", ends)):
        if arr.shape != (b, 2):
            raise HaloError(f"{label} must have shape ({b}, 2), got {arr.shape}")
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    if counts.shape != (b,):
        raise HaloError(f"counts must have shape ({b},), got {counts.shape}")
    if b and (counts.min() < 0 or counts.max() > n):
        raise HaloError(f"counts must lie in [0, {n}]")
    return starts, ends, tasks, counts


def path_lengths(
    starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray, counts: np.ndarray, order: np.ndarray
) -> np.ndarray:
    """Length of every path ``start -> tasks[order] -> end``, shape ``(B,)``; 0 when empty.

    Parameters
    ----------
    starts, ends
        Shape ``(B, 2)``.
    tasks
        Shape ``(B, n, 2)``.
    counts
        Shape ``(B,)``.
    order
        Shape ``(B, n)``, int: the first ``counts[b]`` entries index ``tasks[b]``, ``-1`` after.
    """
    b, n = order.shape
    valid = np.arange(n)[None, :] < counts[:, None]
    pts = np.take_along_axis(tasks, np.where(valid, order, 0)[..., None], axis=1)  # (B, n, 2)
    # Padding slots repeat the end point, so their edges have length zero.
    pts = np.where(valid[..., None], pts, ends[:, None, :])
    path = np.concatenate([starts[:, None], pts, ends[:, None]], axis=1)  # (B, n + 2, 2)
    length = np.linalg.norm(np.diff(path, axis=1), axis=2).sum(axis=1)
    return np.where(counts > 0, length, 0.0)
