"""The training curve: validation makespans against steps, from a run's ``log.csv``."""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib.pyplot as plt

from halo_vrp.errors import HaloError

CURVES = {
    "train_makespan": "train (sampled)",
    "val_centre": "validation, centre depot (greedy)",
    "val_multi": "validation, one depot per robot (greedy)",
}


def plot_training(log_csv: str | Path, ax: plt.Axes | None = None) -> plt.Axes:
    """Draw each makespan column of a training log against the step.

    Parameters
    ----------
    log_csv
        The ``log.csv`` that ``halo_vrp.train.train`` writes.
    ax
        Axes to draw on; a new figure's when ``None``.
    """
    path = Path(log_csv)
    if not path.is_file():
        raise HaloError(f"no training log at {path}")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise HaloError(f"{path}: the training log is empty")
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    steps = [int(r["step"]) for r in rows]
    for key, label in CURVES.items():
        if key in rows[0]:
            ax.plot(steps, [float(r[key]) for r in rows], label=label)
    ax.set_xlabel("step")
    ax.set_ylabel("mean makespan")
    ax.grid(alpha=0.3)
    ax.legend()
    return ax


def save_training_plot(log_csv: str | Path, path: str | Path) -> None:
    """Write ``plot_training`` to an image file."""
    fig, ax = plt.subplots(figsize=(7, 4))
    plot_training(log_csv, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
