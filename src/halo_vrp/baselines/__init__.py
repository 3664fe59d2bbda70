"""Classical min-max baselines: OR-Tools, sweep construction and min-max polishing."""

from halo_vrp.baselines.ortools_minmax import solve_ortools
from halo_vrp.baselines.polish import polish
from halo_vrp.baselines.sweep import solve_sweep

__all__ = ["polish", "solve_ortools", "solve_sweep"]
