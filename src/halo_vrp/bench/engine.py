"""Where a bench's runs execute: this process, a local worker pool, or a Ray cluster.

Every engine maps a function over runs and yields the results as they finish, in any order
(the benches sort their rows afterwards). Workers compute with one numba/torch thread each:
the benches time their runs per core, and the workers share the cores.

Ray is an optional dependency (``pip install -e ".[cluster]"``), imported only by
``RayEngine``. Each run is one Ray task; a task whose worker process dies is run again
by Ray (``max_retries``), and each task's result is taken exactly once, so a killed worker
loses no row and duplicates none.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

from halo_vrp.errors import HaloError

ENGINES = ("local", "ray")
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
RAY_INSTALL = 'pip install -e ".[cluster]" (or pip install "ray[default]==2.60.0")'
# a run's worker can die more than once (a node leaving, the OOM killer); beyond this the bench
# stops with Ray's error instead of looping
MAX_RETRIES = 5


class Engine:
    """Runs a function over items; the base class runs them here, one after the other."""

    def map_unordered(self, fn: Callable[[Any], Any], items: Iterable) -> Iterator:
        """``fn(item)`` for every item, yielded as each finishes (any order)."""
        for item in items:
            yield fn(item)

    def describe(self) -> str:
        """Where the runs ran, for the results file."""
        return "1 process (this one)"

    def close(self) -> None:
        """Release the workers (the engine takes no more work)."""

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextmanager
def _worker_env(values: dict[str, str]):
    """Set environment variables while worker processes are spawned, then restore them.

    The parent's own environment must not change: numba refuses a new thread count once its
    threads run.
    """
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


class LocalPool(Engine):
    """``jobs`` spawned worker processes on this machine, one thread each."""

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise HaloError(f"jobs must be at least 1, got {jobs}")
        self.jobs = jobs
        with _worker_env({"NUMBA_NUM_THREADS": "1"}):
            self._pool = mp.get_context("spawn").Pool(jobs, initializer=_init_worker)

    def map_unordered(self, fn, items) -> Iterator:
        yield from self._pool.imap_unordered(fn, items)

    def describe(self) -> str:
        return f"{self.jobs} worker processes (one thread each)"

    def close(self) -> None:
        self._pool.terminate()
        self._pool.join()


def _import_ray():
    try:
        import ray
    except ImportError:
        raise HaloError(f"--engine ray needs Ray, which is not installed: {RAY_INSTALL}") from None
    return ray


class RayEngine(Engine):
    """Each item a Ray task on the cluster at ``address``, one CPU and one thread each.

    Parameters
    ----------
    address
        A running cluster's address (``HOST:PORT`` of ``ray start --head``, or ``auto``);
        ``None``: the cluster of ``RAY_ADDRESS`` if set, else a private one on this machine
        with ``jobs`` CPUs (all of them when ``None``), shut down by ``close``.
    jobs
        CPUs of a private cluster (ignored with ``address``: the cluster's own count).
    max_retries
        Times a task is run again when its worker dies.
    """

    def __init__(
        self, address: str | None = None, jobs: int | None = None, max_retries: int = MAX_RETRIES
    ) -> None:
        ray = self._ray = _import_ray()
        self.max_retries = max_retries
        self._pending: list = []
        self._owner = not ray.is_initialized()
        if self._owner:
            private = address is None and not os.environ.get("RAY_ADDRESS")
            try:
                ray.init(
                    address=address,
                    num_cpus=jobs if private else None,
                    include_dashboard=False if private else None,
                    runtime_env={"env_vars": dict(WORKER_ENV)},
                    logging_level=logging.ERROR,
                    log_to_driver=False,
                )
            except (ConnectionError, RuntimeError, ValueError) as err:
                raise HaloError(f"cannot reach a Ray cluster at {address}: {err}") from None
        self.cpus = int(ray.cluster_resources().get("CPU", 0))
        self.nodes = sum(node["Alive"] for node in ray.nodes())

    def map_unordered(self, fn, items) -> Iterator:
        ray = self._ray
        task = ray.remote(num_cpus=1, max_retries=self.max_retries)(fn)
        pending = self._pending = [task.remote(item) for item in items]
        while pending:
            # one at a time, so the caller logs each row as soon as it exists
            ready, pending = ray.wait(pending, num_returns=1)
            self._pending = pending
            try:
                result = ray.get(ready[0])
            except ray.exceptions.RayTaskError as err:  # bad input: the one-line error it was
                if isinstance(err.cause, HaloError):
                    raise HaloError(str(err.cause)) from None
                raise
            yield result

    def describe(self) -> str:
        return f"Ray tasks on {self.nodes} node(s), {self.cpus} CPUs (one thread each)"

    def close(self) -> None:
        for ref in self._pending:  # a bench stopped early leaves no work behind
            self._ray.cancel(ref, force=True)
        self._pending = []
        if self._owner:
            self._ray.shutdown()


def make_engine(name: str = "local", jobs: int | None = None, address: str | None = None):
    """The engine ``name`` of ``ENGINES``.

    ``local``: a ``LocalPool`` of ``jobs`` processes, or this process alone when ``jobs``
    is ``None`` or 0; ``ray``: a ``RayEngine`` on ``address``.
    """
    if name not in ENGINES:
        raise HaloError(f"unknown engine {name!r}; choose from {', '.join(ENGINES)}")
    if name == "ray":
        return RayEngine(address, jobs)
    if address is not None:
        raise HaloError("--address names a Ray cluster: it needs --engine ray")
    return LocalPool(jobs) if jobs else Engine()
