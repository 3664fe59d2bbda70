"""Pictures of solutions and training; one function per picture, each taking ``ax=None``."""

from halo_vrp.plotting.animate import animate_run, draw_frame
from halo_vrp.plotting.solution import plot_solution, save_solution_plot
from halo_vrp.plotting.training import plot_training, save_training_plot

__all__ = [
    "animate_run",
    "draw_frame",
    "plot_solution",
    "plot_training",
    "save_solution_plot",
    "save_training_plot",
]
