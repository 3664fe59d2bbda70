"""``solve``: one entry point over every offline method (``halo_vrp.methods``), one budget.

The budget (``halo_vrp.budget.Budget``) is made once, when the solve starts, after the method's
weights and kernels are loaded (``warm_up``): every part of the method reads that one deadline,
and the result's ``runtime_s`` is measured from the same moment.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

from halo_vrp import memory
from halo_vrp.budget import Budget
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.methods import METHODS, default_method, get_method
from halo_vrp.options import SolveOptions
from halo_vrp.solution import Solution
from halo_vrp.threads import pools, solve_threads


@dataclass(frozen=True)
class Result:
    """A solve's record: the solution and how it was made.

    Attributes
    ----------
    solution
        The validated solution.
    method
        What made it, e.g. ``halo-turns4+polish`` (the start's name, then the polish's).
    runtime_s
        Wall time of the solve, without loading weights or compiling kernels (``warm_up``).
    options
        The options it ran with.
    """

    solution: Solution
    method: str
    runtime_s: float
    options: SolveOptions

    def to_dict(self) -> dict:
        """The solve JSON (docs: file formats)."""
        routes = self.solution.to_dict()
        return {
            "instance": routes.pop("instance"),
            "method": self.method,
            **routes,
            "runtime_s": float(self.runtime_s),
            "seed": int(self.options.seed),
        }


def solve_bytes(num_tasks: int, num_robots: int) -> int:
    """About the peak memory of a solve of ``num_tasks`` tasks and ``num_robots`` robots, in
    bytes: rows of ``N + 2`` per robot (the polish's routes and prefix sums, the router's padded
    batch, the decode's scores over turns), some 128 bytes a robot and task."""
    return 128 * num_robots * (num_tasks + 2)


def options_of(options: SolveOptions | None, overrides: dict) -> SolveOptions:
    """``options`` (default: ``SolveOptions()``) with ``overrides`` by field name."""
    known = {f.name for f in fields(SolveOptions)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise HaloError(f"unknown solve options {unknown}; the options are {sorted(known)}")
    return replace(options or SolveOptions(), **overrides)


def budget_of(options: SolveOptions) -> Budget:
    """The budget the options give, started now: their iterations, else their time limit."""
    if options.iterations is not None:
        return Budget.steps(options.iterations)
    return Budget.seconds(options.time_limit)


def solve(
    instance: Instance,
    method: str | None = None,
    options: SolveOptions | None = None,
    **overrides,
) -> Result:
    """Solve one instance with a named method (``halo_vrp.methods.METHODS``).

    ``method=None`` picks ``default_method``. ``options`` (default ``SolveOptions()``),
    with ``overrides`` of its fields by name (``solve(inst, time_limit=0.05)``), say how.
    """
    options = options_of(options, overrides)
    m, n = instance.num_robots, instance.num_tasks
    memory.require(solve_bytes(n, m), f"a solve of {m} robots and {n} tasks")
    name = default_method(instance) if method is None else method
    record = get_method(name)
    if not instance.symmetric and not record.asymmetric:
        takes = ", ".join(n for n, m in METHODS.items() if m.asymmetric)
        raise HaloError(
            f"method {name} needs symmetric costs and this instance's are asymmetric "
            f"(methods for them: {takes})"
        )
    warm_up(instance, name, options)
    with pools(solve_threads(instance.num_tasks, options.threads)):
        budget = budget_of(options)
        started = time.perf_counter()
        solution, made_by = record.run(instance, options, budget)
        solution.validate()
        elapsed = time.perf_counter() - started
    return Result(solution, made_by, elapsed, options)


_WARM: set[tuple] = set()  # what warm_up has loaded in this process


def warm_up(
    instance: Instance,
    method: str | None = None,
    options: SolveOptions | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> None:
    """Load the weights and numba's compiled kernels that ``solve(instance, method, options)``
    runs, once per process, so that no clock counts them (``solve`` calls it too).

    From numba's cache this takes about a second; the first use after an install compiles
    the kernels, about a minute. ``progress(done, total)`` is called after each step, for a
    progress bar.
    """
    options = options or SolveOptions()
    m, n = instance.num_robots, instance.num_tasks
    memory.require(solve_bytes(n, m), f"a solve of {m} robots and {n} tasks")
    record = get_method(default_method(instance) if method is None else method)
    threads = solve_threads(instance.num_tasks, options.threads)
    steps = []
    for name in record.kernels(instance):
        # the warm-up instance runs the network where the instance will: export or torch
        torch_net = name == "halo" and _exported_holds(instance.num_tasks, options.model) is False
        size = 6 if torch_net else 16
        places = len(instance.depots) > 1 or instance.starts is not None
        step = (name, options.model, record.polishes, instance.euclidean, places, threads, size)
        steps.append(step)
    steps = [step for step in steps if step not in _WARM]
    for done, step in enumerate(steps, 1):
        _warm_step(*step)
        _WARM.add(step)
        if progress is not None:
            progress(done, len(steps))


def _exported_holds(num_tasks: int, model: str) -> bool:
    from halo_vrp.allocator.method import exported_for

    return exported_for(num_tasks, model) is not None


def _warm_step(
    name: str, model: str, polish: bool, euclidean: bool, places: bool, threads: int, tasks: int
) -> None:
    """A solve of ``tasks`` tasks with the method ``name`` (then the polish) on ``threads``
    threads, on coordinates or on a matrix, with robots at one place or at several (the sweep's
    assignments): numba compiles or loads each kernel on first use, per thread count (the
    router has a serial kernel and a parallel one, ``halo_vrp.threads``) and per cost form."""
    from halo_vrp.generate import generate

    def tiny(depot: str) -> Instance:
        inst = generate(tasks, 2, seed=0, depot=depot, name="warm-up")
        return inst if euclidean else replace(inst, costs=inst.travel_matrix())

    if name == "ortools":  # a first solution loads OR-Tools' libraries, a second on first use
        from halo_vrp.baselines.ortools_minmax import ortools_routes

        ortools_routes(tiny("centre"), 10.0, solution_limit=1)
        return
    with pools(threads):
        solution, _ = METHODS[name].run(tiny("centre"), SolveOptions(model=model), Budget.steps(0))
        if name == "sweep" and places:  # the exact assignment (scipy's, slow to import) and
            # the greedy one, which anytime takes in a hurry
            from halo_vrp.baselines.sweep import solve_sweep

            for exact in (True, False):
                solve_sweep(tiny("per-robot"), rotations=1, passes=1, exact_assignment=exact)
        if polish:  # by steps: a clock could stop it before its search loop compiles
            from halo_vrp.baselines.polish import polish as run_polish

            run_polish(solution, Budget.steps(5))
