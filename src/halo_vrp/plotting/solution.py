"""Route plots in the style of PyVRP's ``plot_solution``: one function, ``ax=None``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")  # headless by default: robots and CI machines have no display

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from halo_vrp.solution import Solution  # noqa: E402

if TYPE_CHECKING:
    from halo_vrp.maps import Map


def plot_solution(
    solution: Solution,
    ax: plt.Axes | None = None,
    title: bool = True,
    on_map: Map | None = None,
    method: str = "",
) -> plt.Axes:
    """Draw each robot's closed route in its own colour, depots as red squares.

    Parameters
    ----------
    solution
        The routes to draw (instance units).
    ax
        Axes to draw on; a new figure's when ``None``.
    title
        Put the instance name and makespan above the plot.
    on_map
        The map the instance lies on: its obstacles are drawn and every leg follows the map's
        shortest path; without it legs are straight (and positions embedded from a matrix are
        only a picture of the costs).
    method
        What made the routes (``halo_vrp.solve.Result.method``), named in the title.
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    inst = solution.instance
    cmap = plt.get_cmap("tab20" if inst.num_robots > 10 else "tab10")
    lengths = solution.route_lengths()
    longest = int(np.argmax(lengths)) if len(lengths) else -1
    if on_map is not None and on_map.blocked is not None:
        h, w = on_map.blocked.shape
        extent = (0, w * on_map.cell, 0, h * on_map.cell)
        ax.imshow(on_map.blocked, cmap="Greys", vmax=3, extent=extent, zorder=0)
    ax.scatter(*inst.tasks.T, s=8, c="0.4", zorder=2)
    for i, route in enumerate(solution.routes):
        if len(route) == 0:
            continue
        if on_map is None:
            path = np.concatenate(
                [inst.robot_starts[i : i + 1], inst.tasks[route], inst.robot_depots[i : i + 1]]
            )
        else:
            depot = inst.robot_depot_nodes[i]
            nodes = np.concatenate([[depot], len(inst.depots) + route, [depot]])
            path = np.concatenate(
                [on_map.path(a, b) for a, b in zip(nodes[:-1], nodes[1:], strict=True)]
            )
        ax.plot(
            *path.T,
            color=cmap(i % cmap.N),
            lw=2.2 if i == longest else 1.1,
            zorder=3,
            label=f"robot {i}: {lengths[i]:.3f}" if inst.num_robots <= 12 else None,
        )
    ax.scatter(*inst.depots.T, marker="s", s=60, c="red", zorder=4, label="depot")
    if title:
        made = f" ({method})" if method else ""
        ax.set_title(f"{inst.name}: makespan {solution.makespan():.4f}{made}")
    ax.set_aspect("equal")
    if inst.num_robots <= 12:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return ax


def save_solution_plot(
    solution: Solution, path: str | Path, on_map: Map | None = None, method: str = ""
) -> None:
    """Write ``plot_solution`` to an image file and close the figure."""
    fig, ax = plt.subplots(figsize=(7.5, 6))
    plot_solution(solution, ax=ax, on_map=on_map, method=method)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
