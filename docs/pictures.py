"""Draw the pictures of the tutorial page into ``docs/img/``.

Run ``python docs/pictures.py`` (about a minute on one core). Every picture comes from a
generated instance or mission with a fixed seed, so a rerun draws the same routes:

- ``routes.png``: ``halo`` and ``anytime`` on 100 tasks and 10 robots, side by side;
- ``warehouse.png``: the built-in warehouse floor of ``halo map grid``, its routes along the
  aisles;
- ``mission.png``: three moments of an online mission (``roster``, 10 robots, 100 tasks,
  half of them hidden).

The quality-time figures come from ``benchmarks/quality_time.py``.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from halo_vrp import generate, solve  # noqa: E402
from halo_vrp.maps import grid_map, map_instance, warehouse  # noqa: E402
from halo_vrp.online import SimConfig, simulate  # noqa: E402
from halo_vrp.plotting import plot_solution  # noqa: E402
from halo_vrp.plotting.animate import draw_frame  # noqa: E402

OUT = Path(__file__).parent / "img"


def routes() -> None:
    inst = generate(100, 10, seed=0, name="n100_m10")
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, method in zip(axes, ("halo", "anytime"), strict=True):
        result = solve(inst, method)
        plot_solution(result.solution, ax=ax, method=result.method)
        ax.get_legend().remove()
    fig.tight_layout()
    fig.savefig(OUT / "routes.png", dpi=90)
    plt.close(fig)


def warehouse_routes() -> None:
    inst, on_map = map_instance(grid_map(warehouse()), 200, 10, seed=0, name="warehouse")
    fig, ax = plt.subplots(figsize=(10, 5.5))
    result = solve(inst)
    plot_solution(result.solution, ax=ax, on_map=on_map, method=result.method)
    fig.tight_layout()
    fig.savefig(OUT / "warehouse.png", dpi=90)
    plt.close(fig)


def mission() -> None:
    cfg = SimConfig(10, 100, hidden=0.5, seed=0)
    result = simulate(cfg, "roster", trace=True)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    end = result.trace.completions[-1][2]
    for ax, t in zip(axes, (0.0, 0.4 * end, end), strict=True):
        draw_frame(result.trace, cfg, t, ax=ax)
        ax.title.set_fontsize(8)
    fig.tight_layout()
    fig.savefig(OUT / "mission.png", dpi=80)
    plt.close(fig)


def main() -> None:
    OUT.mkdir(exist_ok=True)
    for draw in (routes, warehouse_routes, mission):
        draw()
        print(f"drew {draw.__name__}")


if __name__ == "__main__":
    main()
