"""Pictures of solutions and training; one function per picture, each taking ``ax=None``."""

from halo_vrp.plotting.solution import plot_solution, save_solution_plot

__all__ = ["plot_solution", "save_solution_plot"]
