"""Pictures of solutions and training; one function per picture, each taking ``ax=None``."""

from halo_vrp.plotting.solution import plot_solution, save_solution_plot
from halo_vrp.plotting.training import plot_training, save_training_plot

__all__ = ["plot_solution", "plot_training", "save_solution_plot", "save_training_plot"]
