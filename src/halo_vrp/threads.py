"""Thread pools for solves: one thread for small ones, so that they stay fast on a busy machine.

A solve of a hundred tasks is a few milliseconds of work: a few hundred small torch ops and one
batch of numba routes. With the default pools (a thread per core) torch's OpenMP workers and
numba's workers wake, spin and wait at every op; beside another busy process they fight it for
the cores. Measured on a 2-core machine, 20 instances of 100 tasks and 10 robots, ``halo``,
median time with a CPU-bound process beside it over the quiet time: 1.8x to 2.6x with the
default pools, 1.5x to 1.6x with one thread (``benchmarks/simulator.py``); quiet, one thread
is as fast up to about 200 tasks (``halo`` 5.8 ms at 100 tasks, 11.0 ms at 200 against 12.9 ms
with two threads). Larger solves route big batches, which the pools do speed up (``halo`` at
1,000 tasks: 147 ms on one thread, 98 ms on two), so they keep them.

Online, every replan is small and each robot routes one problem at a time, so a simulation
runs on one thread throughout (``halo_vrp.online.simulator``).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

from halo_vrp.errors import HaloError
from halo_vrp.kernels import ahead_of_time

SERIAL_BELOW_TASKS = 200  # solves of fewer tasks run on one thread (module docstring)


def solve_threads(num_tasks: int, threads: int | None = None) -> int:
    """Threads for a solve of ``num_tasks`` tasks: ``threads`` if given, else one below
    ``SERIAL_BELOW_TASKS`` tasks and every core numba may use above."""
    if threads is not None:
        if threads < 1:
            raise HaloError(f"threads must be at least 1, got {threads}")
        return threads
    if num_tasks < SERIAL_BELOW_TASKS or ahead_of_time():  # the extension's kernels are serial
        return 1
    import numba  # loaded here, not at import: a robot process never needs it

    return numba.config.NUMBA_NUM_THREADS


@contextmanager
def pools(threads: int) -> Iterator[None]:
    """Run the block with ``threads`` numba threads and torch intra-op threads, then restore.

    numba is capped at its launch-time ``NUMBA_NUM_THREADS``. With one thread the numba router
    runs its serial kernel, which wakes no pool at all. torch is set only when already imported:
    a classical solve need not load it; nor numba in an ahead-of-time process that has not
    loaded it (the extension's kernels are serial).
    """
    numba = None
    if not ahead_of_time() or "numba" in sys.modules:
        import numba
    torch = sys.modules.get("torch")
    before_nb = numba.get_num_threads() if numba is not None else None
    before_torch = torch.get_num_threads() if torch is not None else None
    if numba is not None:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    if torch is not None:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if numba is not None:
            numba.set_num_threads(before_nb)
        if torch is not None and before_torch is not None:
            torch.set_num_threads(before_torch)
