"""``solve``: one entry point over every offline method, with an optional min-max polish."""

from __future__ import annotations

import time
from collections.abc import Callable

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution


def _ortools(instance: Instance, time_limit_s: float, seed: int) -> Solution:
    from halo_vrp.baselines import solve_ortools

    return solve_ortools(instance, time_limit_s=time_limit_s, seed=seed)


def _sweep(instance: Instance, time_limit_s: float, seed: int) -> Solution:
    from halo_vrp.baselines import solve_sweep

    return solve_sweep(instance, seed=seed)


def _lkh(instance: Instance, time_limit_s: float, seed: int) -> Solution:
    from halo_vrp.baselines.lkh_minmax import solve_lkh

    return solve_lkh(instance, time_limit_s=time_limit_s, seed=seed)


# name -> (instance, time_limit_s, seed) -> Solution; `halo` registers itself when its model
# module is importable (see _halo below), so the core works without torch being loaded.
METHODS: dict[str, Callable[[Instance, float, int], Solution]] = {
    "ortools": _ortools,
    "sweep": _sweep,
    "lkh": _lkh,
}
DEFAULT_METHOD = "sweep"


def solve(
    instance: Instance,
    method: str = DEFAULT_METHOD,
    *,
    time_limit_s: float = 10.0,
    polish_s: float = 0.0,
    seed: int = 0,
) -> Solution:
    """Solve one instance with a named method, then polish it for ``polish_s`` seconds.

    ``time_limit_s`` bounds the methods that search (OR-Tools); constructions ignore it.
    The returned solution is validated and its ``runtime_s`` covers construction and polish.
    """
    if method not in METHODS:
        raise HaloError(f"unknown method {method!r}; choose from {', '.join(sorted(METHODS))}")
    if polish_s < 0 or time_limit_s <= 0:
        raise HaloError("time limits must be positive")
    start = time.perf_counter()
    solution = METHODS[method](instance, time_limit_s, seed)
    name = method
    if polish_s > 0:
        from halo_vrp.baselines import polish

        solution = polish(solution, time_limit_s=polish_s, seed=seed)
        name = f"{method}+polish"
    solution.validate()
    solution.method = name
    solution.runtime_s = time.perf_counter() - start
    solution.seed = seed
    return solution
