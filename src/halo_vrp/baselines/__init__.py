"""Classical min-max baselines: OR-Tools, sweep construction and min-max polishing."""

from halo_vrp.baselines.ortools_minmax import ortools_routes, solve_ortools
from halo_vrp.baselines.polish import polish
from halo_vrp.baselines.sweep import solve_sweep

__all__ = ["ortools_routes", "polish", "solve_ortools", "solve_sweep"]
