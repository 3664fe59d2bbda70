"""``solve``: one entry point over every offline method, within one time budget.

The default method, ``anytime``, starts from the construction that polishes best within the
budget and polishes it (``halo_vrp.baselines.polish``) until the budget's end. One depot and
fewer than 10 robots: the ``halo`` decode, whose allocation matches the sweep's at half its
time and so leaves the polish more of a small budget. Otherwise (robots at several places, or
10 robots and more, where the decode grows slow and the sweep fast), or when the decode's
estimated time would not leave a sixth of the budget: the sweep's first pass (one assignment,
one rotation), a fraction of the whole sweep's time (``docs/design.md``, "The anytime solve").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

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
        Wall budget of the searching methods: ``anytime``'s whole solve, start included, and
        OR-Tools' and LKH's search. The constructions (``halo``, ``sweep``) ignore it.
    iterations
        ``anytime``: ruin-and-recreate steps of the polish instead of the clock, so that the
        solution depends on the seed alone; ``None``: until ``time_limit_s``.
    seed
        Seeds every random choice; same seed, same solution.
    turns
        HALO: anchor turns decoded, the best routed allocation kept; ``None``: the decoder's
        default (``halo_vrp.allocator.decode.default_turns``: 4, or 1 above 20 robots), 1: greedy
        (one argmax routed once).
    samples
        HALO: allocations sampled from each turn's ``P`` besides its argmax (0: none).
    model
        HALO weights: a shipped name (``default``, ``paper``, ``online``) or a checkpoint path.
    load_rounds
        HALO: rounds of load feedback before decoding; ``None``: the decoder's default
        (``halo_vrp.allocator.decode.LOAD_ROUNDS``), 0: none.
    threads
        numba and torch threads of the solve; ``None``: one below
        ``halo_vrp.threads.SERIAL_BELOW_TASKS`` tasks, else every core
        (``halo_vrp.threads.solve_threads``). The solution does not depend on it.
    """

    time_limit_s: float = 1.0
    iterations: int | None = None
    seed: int = 0
    turns: int | None = None
    samples: int = 0
    model: str = "default"
    load_rounds: int | None = None
    threads: int | None = None

    def __post_init__(self) -> None:
        if not self.time_limit_s > 0:
            raise HaloError(f"time limit must be positive, got {self.time_limit_s}")
        if self.iterations is not None and self.iterations < 0:
            raise HaloError(f"iterations must be non-negative, got {self.iterations}")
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
    from halo_vrp.allocator.exported import exported_network

    net = exported_network(model)
    return net if net is not None and num_tasks >= net.min_tasks else None


def _halo(instance: Instance, opts: SolveOptions) -> Solution:
    from halo_vrp.allocator.decode import LOAD_ROUNDS, decode

    rounds = LOAD_ROUNDS if opts.load_rounds is None else opts.load_rounds
    kw = dict(turns=opts.turns, samples=opts.samples, seed=opts.seed, load_rounds=rounds)
    net = _exported(instance.num_tasks, opts.model)
    if net is not None:
        return decode(instance, net.scores, anchored=net.symmetry != "none", **kw)
    # a checkpoint, or fewer tasks than the export holds: the torch network
    from halo_vrp.allocator.model import load_network
    from halo_vrp.allocator.policy import allocate

    return allocate(load_network(opts.model), instance, **kw)


# Below this much time left after the start a polish would spend it on its set-up (costs and
# neighbour lists) and overrun the budget: the start is returned as it is.
MIN_POLISH_S = 0.002


HALO_START_BELOW_ROBOTS = 10  # anytime starts from the halo decode below this fleet size


def halo_start(instance: Instance) -> bool:
    """Whether ``anytime`` starts from the ``halo`` decode: every robot starts and ends at one
    place, and there are fewer than ``HALO_START_BELOW_ROBOTS`` of them."""
    places = np.concatenate([instance.robot_starts, instance.robot_depots])
    return instance.num_robots < HALO_START_BELOW_ROBOTS and bool((places == places[0]).all())


# What the starts take on the reference machine (one thread of a 2-core box), to choose one
# that fits a budget: the halo decode 0.5 ms and, per turn, 15 us a task plus 0.01 us per task
# squared (3.7, 6.5 and 101 ms at 50, 100 and 1,000 tasks with 4 turns); the exact assignment
# of the sweep's first pass with robots at several places 0.09 us per task squared (90 ms at
# 1,000 tasks).
def decode_time_s(num_tasks: int, turns: int) -> float:
    """The halo decode's estimated time on ``num_tasks`` tasks with ``turns`` turns."""
    return 5e-4 + turns * (1.5e-5 * num_tasks + 1e-8 * num_tasks**2)


def assignment_time_s(num_tasks: int) -> float:
    """The sweep's exact capacitated assignment's estimated time on ``num_tasks`` tasks."""
    return 9e-8 * num_tasks**2


def first_pass_time_s(num_tasks: int) -> float:
    """The sweep's first pass's estimated routing time (15 us a task: 17.5 ms at pcb1173)."""
    return 1.5e-5 * num_tasks


def polish_setup_s(num_tasks: int) -> float:
    """The polish's estimated set-up and first call, and ``MIN_POLISH_S`` to search in: 12 us
    a task, of which the costs and neighbour lists take 6 (7 ms at pcb1173) and bringing every
    route of a hurried start to its intra-route optimum, which no clock can cut, most of the
    rest (2.3-3.7 ms at rat783)."""
    return MIN_POLISH_S + 1.2e-5 * num_tasks


def _start(instance: Instance, opts: SolveOptions, budget_s: float | None) -> Solution:
    """``anytime``'s start for a budget (``None``: no clock): the halo decode where
    ``halo_start`` allows it and its estimated time leaves a sixth of the budget; else the
    sweep's first pass, its assignment exact where that takes at most half the budget, and its
    routes with the router's kicks where those take at most half too.

    Below those, the decode or the exact assignment alone would overrun the budget: at 5 ms,
    100 tasks and 5 robots, the 4-turn decode ran 2.3 times over it beside another worker.
    Decoding fewer turns to fit was no better than the sweep's first pass polished.
    """
    from halo_vrp.allocator.decode import default_turns
    from halo_vrp.baselines import solve_sweep
    from halo_vrp.routing.numba_router import NumbaRouter

    n = instance.num_tasks
    turns = opts.turns or default_turns(instance.num_robots)
    if halo_start(instance) and (budget_s is None or 1.2 * decode_time_s(n, turns) <= budget_s):
        return _halo(instance, opts)
    exact = budget_s is None or assignment_time_s(n) <= budget_s / 2
    # in a hurry, routes without the router's kicks: 2.5-3 times faster (pcb1173, 3 robots:
    # 7.4 ms against 17.5 ms), the start up to 7 % longer
    hurry = budget_s is not None and first_pass_time_s(n) > budget_s / 2
    router = NumbaRouter(kicks=0) if hurry else None
    start = solve_sweep(
        instance, router, rotations=1, passes=1, seed=opts.seed, exact_assignment=exact
    )
    start.method = "sweep-1pass"
    return start


def _anytime(instance: Instance, opts: SolveOptions) -> Solution:
    from halo_vrp.baselines import polish

    t_start = time.perf_counter()
    if opts.iterations is not None:
        start = _start(instance, opts, None)
        return polish(start, time_limit_s=None, seed=opts.seed, max_iterations=opts.iterations)
    start = _start(instance, opts, opts.time_limit_s)
    left = opts.time_limit_s - (time.perf_counter() - t_start)
    if left < polish_setup_s(instance.num_tasks):
        return start
    return polish(start, time_limit_s=left, seed=opts.seed)


METHODS: dict[str, Callable[[Instance, SolveOptions], Solution]] = {
    "anytime": _anytime,
    "halo": _halo,
    "sweep": _sweep,
    "ortools": _ortools,
    "lkh": _lkh,
}
DEFAULT_METHOD = "anytime"
# Methods that take asymmetric costs: the others reverse paths (2-opt) or need LKH's TSP form.
ASYMMETRIC_METHODS = ("ortools",)


def default_method(instance: Instance) -> str:
    """The method ``solve`` uses when none is named: ``DEFAULT_METHOD``, or OR-Tools for
    asymmetric costs, which only it takes."""
    return DEFAULT_METHOD if instance.symmetric else "ortools"


_WARM: set[tuple] = set()  # what warm_up has loaded in this process


def warm_up(
    instance: Instance,
    method: str | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    **options,
) -> None:
    """Load the weights and numba's compiled kernels that ``solve(instance, method, ...)``
    runs, once per process, so that no clock counts them (``solve`` calls it too).

    From numba's cache this takes about a second; the first use after an install compiles
    the kernels, about a minute.
    ``progress(done, total)`` is called after each step, for a progress bar. OR-Tools and LKH
    have nothing to warm.
    """
    method = default_method(instance) if method is None else method
    if method in ("ortools", "lkh"):
        return
    opts = SolveOptions(**options)
    threads = solve_threads(instance.num_tasks, opts.threads)
    polished = method == "anytime"
    methods = [method]
    if polished:  # the starts anytime takes on this layout, by budget (``_start``)
        methods = ["halo", "sweep"] if halo_start(instance) else ["sweep"]
    steps = []
    for method in methods:
        # the warm-up instance runs the network where the instance will: export or torch
        size = 6 if method == "halo" and _exported(instance.num_tasks, opts.model) is None else 16
        steps.append((method, opts.model, polished, instance.euclidean, threads, size))
    steps = [step for step in steps if step not in _WARM]
    for done, step in enumerate(steps, 1):
        _warm_step(*step)
        _WARM.add(step)
        if progress is not None:
            progress(done, len(steps))


def _warm_step(
    method: str, model: str, polish: bool, euclidean: bool, threads: int, tasks: int
) -> None:
    """A solve of ``tasks`` tasks with ``method`` (then the polish) on ``threads`` threads, on
    coordinates or on a matrix: numba compiles or loads each kernel on first use, per thread
    count (the router has a serial kernel and a parallel one, ``halo_vrp.threads``) and per
    cost form."""
    from halo_vrp.generate import generate

    tiny = generate(tasks, 2, seed=0, name="warm-up")
    if not euclidean:
        tiny = replace(tiny, costs=tiny.travel_matrix())
    with pools(threads):
        solution = METHODS[method](tiny, SolveOptions(model=model, time_limit_s=0.01))
        if method == "sweep":  # and its greedy assignment, which anytime takes in a hurry
            from halo_vrp.baselines import solve_sweep

            scattered = generate(tasks, 2, seed=0, depot="per-robot", name="warm-up")
            if not euclidean:
                scattered = replace(scattered, costs=scattered.travel_matrix())
            solve_sweep(scattered, rotations=1, passes=1, exact_assignment=False)
        if polish:  # by iterations: a clock could stop it before its search loop compiles
            from halo_vrp.baselines import polish as run_polish

            run_polish(solution, time_limit_s=None, max_iterations=5)


def solve(instance: Instance, method: str | None = None, **options) -> Solution:
    """Solve one instance with a named method.

    ``method=None`` picks ``default_method``. ``options`` are the fields of
    ``SolveOptions``. The returned solution is validated; its ``runtime_s`` is the solve's
    wall time (not model loading or numba's compilation, which ``warm_up`` does first).
    """
    method = default_method(instance) if method is None else method
    if method not in METHODS:
        raise HaloError(f"unknown method {method!r}; choose from {', '.join(sorted(METHODS))}")
    if not instance.symmetric and method not in ASYMMETRIC_METHODS:
        raise HaloError(
            f"method {method} needs symmetric costs and this instance's are asymmetric "
            f"(methods for them: {', '.join(ASYMMETRIC_METHODS)})"
        )
    opts = SolveOptions(**options)
    warm_up(instance, method, **options)
    with pools(solve_threads(instance.num_tasks, opts.threads)):
        start = time.perf_counter()
        solution = METHODS[method](instance, opts)
        solution.validate()
        elapsed = time.perf_counter() - start
    solution.method = solution.method or method
    solution.runtime_s = elapsed
    solution.seed = opts.seed
    return solution
