"""The offline methods, each named once: ``METHODS``, what ``solve`` and the command line run.

A method is a function ``(instance, options, budget) -> (solution, name)``: the solution and
the name of what made it (``halo-turns4+polish``, the start's name before the polish's). Its
record says what the rest of the package needs to know of it: whether it runs within the
wall budget, whether it takes asymmetric costs, and which methods' kernels it runs, for
``halo_vrp.solve.warm_up`` to load before a clock starts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from halo_vrp.budget import Budget
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.options import SolveOptions
from halo_vrp.solution import Solution

Run = Callable[[Instance, SolveOptions, Budget], tuple[Solution, str]]


def _halo(instance: Instance, options: SolveOptions, budget: Budget) -> tuple[Solution, str]:
    from halo_vrp.allocator.method import solve_halo

    return solve_halo(instance, options)


def _sweep(instance: Instance, options: SolveOptions, budget: Budget) -> tuple[Solution, str]:
    from halo_vrp.baselines.sweep import solve_sweep

    return solve_sweep(instance), "sweep"


def _clock(budget: Budget, method: str) -> float:
    """The seconds left for a method that runs on the clock alone."""
    if not budget.timed:
        raise HaloError(f"{method} has no step count: it runs within a time limit")
    return budget.left()


def _ortools(instance: Instance, options: SolveOptions, budget: Budget) -> tuple[Solution, str]:
    from halo_vrp.baselines.ortools_minmax import solve_ortools

    return solve_ortools(instance, time_limit=_clock(budget, "ortools")), "ortools"


def _lkh(instance: Instance, options: SolveOptions, budget: Budget) -> tuple[Solution, str]:
    from halo_vrp.baselines.lkh_minmax import solve_lkh

    seconds = _clock(budget, "lkh")
    return solve_lkh(instance, time_limit=seconds, seed=options.seed), "lkh"


def _anytime(instance: Instance, options: SolveOptions, budget: Budget) -> tuple[Solution, str]:
    from halo_vrp.baselines.anytime import solve_anytime

    return solve_anytime(instance, options, budget)


def _anytime_kernels(instance: Instance) -> tuple[str, ...]:
    from halo_vrp.baselines.anytime import halo_start

    return ("halo", "sweep") if halo_start(instance) else ("sweep",)


@dataclass(frozen=True)
class Method:
    """One offline method.

    Attributes
    ----------
    name
        What ``solve`` and ``--method`` call it.
    run
        ``(instance, options, budget) -> (solution, name of what made it)``.
    budgeted
        It runs within the wall budget (``time_limit``); the others ignore it.
    asymmetric
        It takes asymmetric costs; the others reverse paths (2-opt) or need LKH's TSP form.
    kernels
        ``instance ->`` the methods whose compiled kernels it runs on that instance (``warm_up``
        loads them); ``polishes``: and the polish's.
    polishes
        It runs the polish after its start.
    help
        One line for ``halo solve --help``.
    """

    name: str
    run: Run
    budgeted: bool
    asymmetric: bool
    kernels: Callable[[Instance], tuple[str, ...]]
    polishes: bool
    help: str


def _itself(name: str) -> Callable[[Instance], tuple[str, ...]]:
    return lambda instance: (name,)


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("anytime", _anytime, True, False, _anytime_kernels, True,
               "a start that fits the budget, then the min-max polish to its end"),
        Method("halo", _halo, False, False, _itself("halo"), False,
               "the network allocates, the router routes each robot's share"),
        Method("sweep", _sweep, False, False, _itself("sweep"), False,
               "cluster first (equal-cost sectors or a balanced assignment), route second"),
        Method("ortools", _ortools, True, True, _itself("ortools"), False,
               "OR-Tools routing with a global span cost on route times"),
        Method("lkh", _lkh, True, False, lambda instance: (), False,
               "LKH-3's min-max mTSP (the lkh extra)"),
    )
}  # fmt: skip
DEFAULT_METHOD = "anytime"


def default_method(instance: Instance) -> str:
    """The method ``solve`` uses when none is named: ``DEFAULT_METHOD``, or the first method
    that takes asymmetric costs when the instance's are."""
    if instance.symmetric:
        return DEFAULT_METHOD
    return next(name for name, m in METHODS.items() if m.asymmetric)


def get_method(name: str) -> Method:
    """The method ``name``, or one ``HaloError`` line naming the others."""
    if name not in METHODS:
        raise HaloError(f"unknown method {name!r}; choose from {', '.join(sorted(METHODS))}")
    return METHODS[name]
