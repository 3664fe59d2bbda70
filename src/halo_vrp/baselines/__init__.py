"""Classical min-max baselines: OR-Tools, sweep construction and min-max polishing.

The names load on first use: a sweep needs neither OR-Tools nor the polish's kernels.
"""

from importlib import import_module

_EXPORTS = {
    "ortools_routes": "halo_vrp.baselines.ortools_minmax",
    "solve_ortools": "halo_vrp.baselines.ortools_minmax",
    "polish": "halo_vrp.baselines.polish",
    "solve_sweep": "halo_vrp.baselines.sweep",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(_EXPORTS[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
