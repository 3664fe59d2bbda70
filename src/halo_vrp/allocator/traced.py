"""The allocator network traced together with its graph builder: the online group splits.

At batch 1 the graph builder and the network are about 650 small ops, and in eager mode Python
dispatch is most of their cost. Traced as one graph by ``torch.jit.trace`` and frozen, they run
about twice as fast (a group split of 3 robots and 40 tasks online: 1.41 ms against 1.74 ms
with only the network traced). The offline decode runs the ONNX export instead
(``halo_vrp.allocator.exported``), which needs no torch.

The trace records sizes as traced values, so it holds for any batch, robot and task count
except where Python branches on the task count: the graph's ``kk`` edges per task
(``min(knn, n - 1)``; one trace per value, about 0.3 s each) and, below ``TRACED_MIN_TASKS``
tasks, the network's spacing estimate. Each trace is checked against the eager path on shapes
unlike the traced one, and not used on any difference or if tracing fails (some custom
checkpoint): results are bit-identical to the eager path.
"""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import torch

from halo_vrp.allocator.model import load_network

TRACED_MIN_TASKS = 3  # below, the network's spacing estimate branches: the eager path runs


def _neighbours(name: str, n: int) -> int:
    """The task-task edges per task of an ``n``-task graph (a Python branch of the builder)."""
    return min(load_network(name).config.knn, n - 1)


def traced_log_probs(name: str, n: int):
    """``(starts, ends, tasks) -> log P`` for graphs of ``n`` tasks, or ``None`` (too few tasks,
    or untraceable): float32 tensors ``(B, M, 2)``, ``(B, M, 2)``, ``(B, n, 2)`` to
    ``(B, n, M)``, what ``halo_vrp.allocator.policy.log_probs`` gives without load rounds."""
    return _traced(name, _neighbours(name, n)) if n >= TRACED_MIN_TASKS else None


def warm_up(name: str) -> None:
    """Build the traces of ``name`` for every edge count of the online group splits before a
    clock starts."""
    for n in range(TRACED_MIN_TASKS, load_network(name).config.knn + 2):
        traced_log_probs(name, n)


def _inputs(b: int, m: int, n: int, seed: int) -> tuple[torch.Tensor, ...]:
    """Random inputs for the checks: ``b`` graphs of ``m`` robots and ``n`` tasks."""
    rng = np.random.default_rng(seed)
    xy = rng.random((3, b, m + n, 2)).astype(np.float32)
    return tuple(torch.from_numpy(a.copy()) for a in (xy[0, :, :m], xy[1, :, :m], xy[2, :, m:]))


@cache
def _traced(name: str, kk: int):
    """The trace of ``build_graph`` then the network's log P, checked against the eager path,
    or ``None``."""
    from halo_vrp.allocator.graph import build_graph

    model = load_network(name)
    knn = model.config.knn

    class _Network(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = model

        def forward(self, starts, ends, tasks):
            return self.net(build_graph(starts, ends, tasks, k=knn))

    def eager(starts, ends, tasks):
        return model(build_graph(starts, ends, tasks, k=knn))

    try:
        # the trace warns about those Python branches (the check below is what guards them),
        # and torch 2.13 calls tracing deprecated (were it gone, the eager model runs)
        with torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            # the one task count with kk edges below knn, else any above it
            sizes = [kk + 1] * 3 if kk < knn else [24, 150, 30]
            traced = torch.jit.trace(
                _Network().eval(), _inputs(2, 3, sizes[0], 0), check_trace=False
            )
            traced = torch.jit.freeze(traced.eval())
            for b, m, n, seed in ((1, 2, sizes[1], 1), (3, 7, sizes[2], 2), (5, 1, sizes[0], 3)):
                x = _inputs(b, m, n, seed)
                if not torch.equal(traced(*x), eager(*x)):
                    return None
    except Exception:  # noqa: BLE001 - any failure to trace just means the eager model
        return None
    return traced
