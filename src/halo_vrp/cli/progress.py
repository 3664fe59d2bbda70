"""What the command line shows while it waits: the first run's compile, a bar that moves.

numba compiles each kernel at its first run after an install (the router alone takes about 20 s
on one core), and the ahead-of-time extension is built once (about 15 s). The bar appears once
such a wait has lasted ``QUIET_S`` and names the kernel being compiled; a thread redraws it
every quarter second, so its clock moves through a long compile too.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

QUIET_S = 2.0  # a warm run loads its kernels from the cache in about a second: no bar


@contextmanager
def compile_bar() -> Iterator[None]:
    """Within the block, a progress bar of the kernels compiled (``halo_vrp.kernels.watching``),
    shown only when the block outlasts ``QUIET_S`` while compiling."""
    from tqdm import tqdm

    from halo_vrp.kernels import watching

    started = time.perf_counter()
    state = {"bar": None, "done": 0, "now": ""}
    stop = threading.Event()
    lock = threading.Lock()

    def watch(name: str) -> None:
        with lock:
            state["done"] += 1
            state["now"] = name

    def draw() -> None:
        while not stop.wait(0.25):
            with lock:
                if state["done"] == 0 or time.perf_counter() - started < QUIET_S:
                    continue
                if state["bar"] is None:
                    text = "first use after an install: compiling the kernels, once"
                    state["bar"] = tqdm(desc=text, unit="kernel", leave=False)
                bar = state["bar"]
                bar.n = state["done"]
                bar.set_postfix_str(state["now"], refresh=False)
                bar.refresh()

    ticker = threading.Thread(target=draw, daemon=True)
    ticker.start()
    try:
        with watching(watch):
            yield
    finally:
        stop.set()
        ticker.join()
        if state["bar"] is not None:
            state["bar"].close()
