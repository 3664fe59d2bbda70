"""Classical min-max baselines: OR-Tools, sweep construction and min-max polishing.

OR-Tools' names load on first use: a sweep or a polish does not need OR-Tools, which takes a
while to import. (``polish`` cannot be lazy: it is also the name of its own module.)
"""

from importlib import import_module

from halo_vrp.baselines.polish import polish
from halo_vrp.baselines.sweep import solve_sweep

_LAZY = {
    "ortools_routes": "halo_vrp.baselines.ortools_minmax",
    "solve_ortools": "halo_vrp.baselines.ortools_minmax",
}
__all__ = ["ortools_routes", "polish", "solve_ortools", "solve_sweep"]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(_LAZY[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
