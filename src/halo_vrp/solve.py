"""``solve``: one entry point over every offline method, with an optional min-max polish."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution
from halo_vrp.threads import pools, solve_threads


@dataclass(frozen=True)
class SolveOptions:
    """What the methods may use; each reads only its own fields.

    Parameters
    ----------
    time_limit_s
        Search limit of the searching methods (OR-Tools, LKH); constructions ignore it.
    seed
        Seeds every random choice; same seed, same solution.
    turns
        HALO: anchor turns decoded, the best routed allocation kept; ``None``: the decoder's
        default (``halo_vrp.decode.default_turns``: 4, or 1 above 20 robots), 1: greedy
        (one argmax routed once).
    samples
        HALO: allocations sampled from each turn's ``P`` besides its argmax (0: none).
    model
        HALO weights: a shipped name (``default``, ``paper``, ``online``) or a checkpoint path.
    load_rounds
        HALO: rounds of load feedback before decoding; ``None``: the decoder's default
        (``halo_vrp.decode.LOAD_ROUNDS``), 0: none.
    threads
        numba and torch threads of the solve; ``None``: one below
        ``halo_vrp.threads.SERIAL_BELOW_TASKS`` tasks, else every core
        (``halo_vrp.threads.solve_threads``). The solution does not depend on it.
    """

    time_limit_s: float = 10.0
    seed: int = 0
    turns: int | None = None
    samples: int = 0
    model: str = "default"
    load_rounds: int | None = None
    threads: int | None = None

    def __post_init__(self) -> None:
        if not self.time_limit_s > 0:
            raise HaloError(f"time limit must be positive, got {self.time_limit_s}")
        if self.turns is not None and self.turns < 1:
            raise HaloError(f"turns must be at least 1, got {self.turns}")
        if self.samples < 0:
            raise HaloError(f"samples must be non-negative, got {self.samples}")
        if self.load_rounds is not None and self.load_rounds < 0:
            raise HaloError(f"load rounds must be non-negative, got {self.load_rounds}")
        if self.threads is not None and self.threads < 1:
            raise HaloError(f"threads must be at least 1, got {self.threads}")


def _ortools(instance: Instance, opts: SolveOptions) -> Solution:
    from halo_vrp.baselines import solve_ortools

    return solve_ortools(instance, time_limit_s=opts.time_limit_s, seed=opts.seed)


def _sweep(instance: Instance, opts: SolveOptions) -> Solution:
    from halo_vrp.baselines import solve_sweep

    return solve_sweep(instance, seed=opts.seed)


def _lkh(instance: Instance, opts: SolveOptions) -> Solution:
    from halo_vrp.baselines.lkh_minmax import solve_lkh

    return solve_lkh(instance, time_limit_s=opts.time_limit_s, seed=opts.seed)


def _exported(num_tasks: int, model: str):
    """The ONNX export that runs ``model`` on ``num_tasks`` tasks without torch, or ``None``
    (a checkpoint, or fewer tasks than the export holds)."""
    from halo_vrp.exported import exported_network

    net = exported_network(model)
    return net if net is not None and num_tasks >= net.min_tasks else None


def _halo(instance: Instance, opts: SolveOptions) -> Solution:
    from halo_vrp.decode import LOAD_ROUNDS, decode

    rounds = LOAD_ROUNDS if opts.load_rounds is None else opts.load_rounds
    kw = dict(turns=opts.turns, samples=opts.samples, seed=opts.seed, load_rounds=rounds)
    net = _exported(instance.num_tasks, opts.model)
    if net is not None:
        return decode(instance, net.scores, anchored=net.symmetry != "none", **kw)
    # a checkpoint, or fewer tasks than the export holds: the torch network
    from halo_vrp.model import halo_model
    from halo_vrp.policy import allocate

    return allocate(halo_model(opts.model), instance, **kw)


METHODS: dict[str, Callable[[Instance, SolveOptions], Solution]] = {
    "halo": _halo,
    "sweep": _sweep,
    "ortools": _ortools,
    "lkh": _lkh,
}
DEFAULT_METHOD = "halo"
# Methods that take asymmetric costs: the others reverse paths (2-opt) or need LKH's TSP form.
ASYMMETRIC_METHODS = ("ortools",)


def default_method(instance: Instance) -> str:
    """The method ``solve`` uses when none is named: ``DEFAULT_METHOD``, or OR-Tools for
    asymmetric costs, which only it takes."""
    return DEFAULT_METHOD if instance.symmetric else "ortools"


def _run(instance: Instance, method: str, opts: SolveOptions, polish_s: float) -> Solution:
    solution = METHODS[method](instance, opts)
    if polish_s > 0:
        from halo_vrp.baselines import polish

        method_name = solution.method
        solution = polish(solution, time_limit_s=polish_s, seed=opts.seed)
        solution.method = method_name
    return solution


_WARM: set[tuple] = set()  # what warm_up has loaded in this process


def warm_up(
    instance: Instance,
    method: str | None = None,
    *,
    polish_s: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
    **options,
) -> None:
    """Load the weights and numba's compiled kernels that ``solve(instance, method, ...)``
    runs, once per process, so that no clock counts them (``solve`` calls it too).

    From numba's cache this takes about a second; the first use after an install compiles
    the kernels, about a minute.
    ``progress(done, total)`` is called after each of the steps (the method's construction,
    then the polish), for a progress bar. OR-Tools and LKH have nothing to warm.
    """
    method = default_method(instance) if method is None else method
    opts = SolveOptions(**options)
    threads = solve_threads(instance.num_tasks, opts.threads)
    # the warm-up instance runs the network where the instance will: export or torch
    size = 6 if method == "halo" and _exported(instance.num_tasks, opts.model) is None else 16
    steps = []
    if method not in ("ortools", "lkh"):
        steps.append((method, opts.model, False, instance.euclidean, threads, size))
        if polish_s > 0:
            steps.append((method, opts.model, True, instance.euclidean, threads, size))
    elif polish_s > 0:
        steps.append(("sweep", opts.model, True, instance.euclidean, threads, size))
    todo = [step for step in steps if step not in _WARM]
    for done, step in enumerate(todo, 1):
        _warm_step(*step)
        _WARM.add(step)
        if progress is not None:
            progress(done, len(todo))


def _warm_step(
    method: str, model: str, polish: bool, euclidean: bool, threads: int, tasks: int
) -> None:
    """A solve of ``tasks`` tasks with ``method`` (then the polish) on ``threads`` threads, on
    coordinates or on a matrix: numba compiles or loads each kernel on first use, per thread
    count (the router has a serial kernel and a parallel one, ``halo_vrp.threads``) and per
    cost form."""
    from dataclasses import replace

    from halo_vrp.generate import generate

    tiny = generate(tasks, 2, seed=0, name="warm-up")
    if not euclidean:
        tiny = replace(tiny, costs=tiny.travel_matrix())
    with pools(threads):
        solution = METHODS[method](tiny, SolveOptions(model=model, time_limit_s=0.01))
        if polish:  # by iterations: a clock could stop it before its search loop compiles
            from halo_vrp.baselines import polish as run_polish

            run_polish(solution, time_limit_s=None, max_iterations=5)


def solve(
    instance: Instance,
    method: str | None = None,
    *,
    polish_s: float = 0.0,
    **options,
) -> Solution:
    """Solve one instance with a named method, then polish it for ``polish_s`` seconds.

    ``method=None`` picks ``default_method``. ``options`` are the fields of
    ``SolveOptions``. The returned solution is validated; its ``runtime_s`` covers
    construction and polish (not model loading).
    """
    method = default_method(instance) if method is None else method
    if method not in METHODS:
        raise HaloError(f"unknown method {method!r}; choose from {', '.join(sorted(METHODS))}")
    if not polish_s >= 0:
        raise HaloError(f"polish time must be >= 0, got {polish_s}")
    if not instance.symmetric and (method not in ASYMMETRIC_METHODS or polish_s > 0):
        what = "the polish" if method in ASYMMETRIC_METHODS else f"method {method}"
        raise HaloError(
            f"{what} needs symmetric costs and this instance's are asymmetric "
            f"(methods for them: {', '.join(ASYMMETRIC_METHODS)}, without polish)"
        )
    opts = SolveOptions(**options)
    warm_up(instance, method, polish_s=polish_s, **options)
    with pools(solve_threads(instance.num_tasks, opts.threads)):
        start = time.perf_counter()
        solution = _run(instance, method, opts, polish_s)
        solution.validate()
        elapsed = time.perf_counter() - start
    name = solution.method or method
    if polish_s > 0:
        name = f"{name}+polish"
    solution.method = name
    solution.runtime_s = elapsed
    solution.seed = opts.seed
    return solution
