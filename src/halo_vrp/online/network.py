"""The allocator network as the online policies run it: shipped weights, traced, per group.

Online the network splits the tasks of a small group of robots at almost every replan, so the
per-call cost matters: the graph builder and the network run as one trace
(:func:`traced_network`) of what :func:`halo_vrp.policy.log_probs` runs without load rounds.
"""

from __future__ import annotations

import warnings
from functools import cache

import numpy as np
import torch


@cache
def shipped_model(name: str):
    """The network ``name`` (shipped weights by name, or a checkpoint path) in eval mode."""
    from halo_vrp.solve import halo_model

    model = halo_model(name)
    model.eval()
    return model


TRACED_MIN_TASKS = 3  # below, the network's spacing estimate branches: the eager path runs


def _neighbours(name: str, n: int) -> int:
    """The task-task edges per task of an ``n``-task graph (a Python branch of the builder)."""
    return min(shipped_model(name).config.knn, n - 1)


def traced_network(name: str, n: int):
    """:func:`_traced` for graphs of ``n`` tasks, or ``None`` (too few tasks, or untraceable)."""
    return _traced(name, _neighbours(name, n)) if n >= TRACED_MIN_TASKS else None


def warm_up_network(name: str) -> None:
    """Build every trace of ``name`` (one per edge count, about 0.3 s each) before a run."""
    for n in range(TRACED_MIN_TASKS, shipped_model(name).config.knn + 2):
        traced_network(name, n)


@cache
def _traced(name: str, kk: int):
    """``build_graph`` then ``shipped_model(name)``, traced by ``torch.jit.trace`` and frozen,
    or ``None``.

    At batch 1 the graph and the network are about 650 small ops, and in eager mode Python
    dispatch is most of their cost; with the graph in the trace a group split of 3 robots and
    40 tasks takes 1.41 ms against 1.74 ms with only the network traced (2 robots and 12 tasks:
    1.15 against 2.20 ms). The trace records sizes as traced values, so it holds for any robot
    and task count except where Python branches on the task count: the graph's ``kk`` edges
    per task (``min(knn, n - 1)``; one trace per value) and, below :data:`TRACED_MIN_TASKS`
    tasks, the network's spacing estimate. Each trace is checked against the eager path on
    shapes unlike the traced one, and not used on any difference or if tracing fails (some
    custom checkpoint). Results are bit-identical to :func:`halo_vrp.policy.log_probs` without
    load rounds.

    Returns
    -------
    callable or None
        ``(starts, ends, tasks) -> log P``: float32 tensors of shape ``(1, g, 2)``,
        ``(1, g, 2)``, ``(1, k, 2)`` to ``(1, k, g)``.
    """
    from halo_vrp.graph import build_graph

    model = shipped_model(name)
    knn = model.config.knn

    class _Network(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = model

        def forward(self, starts, ends, tasks):
            return self.net(build_graph(starts, ends, tasks, k=knn))

    def inputs(m: int, n: int, seed: int):
        xy = np.random.default_rng(seed).random((3, m + n, 2)).astype(np.float32)
        return tuple(
            torch.from_numpy(a.copy()) for a in (xy[None, 0, :m], xy[None, 1, :m], xy[None, 2, m:])
        )

    try:
        # the trace warns about those Python branches (the check below is what guards them),
        # and torch 2.13 calls tracing deprecated (were it gone, the eager model runs)
        with torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            # the one task count with kk edges below knn, else any above it
            sizes = [kk + 1] * 3 if kk < knn else [24, 150, 30]
            traced = torch.jit.trace(_Network().eval(), inputs(3, sizes[0], 0), check_trace=False)
            traced = torch.jit.freeze(traced.eval())
            for m, n, seed in ((2, sizes[1], 1), (7, sizes[2], 2), (1, sizes[0], 3)):
                x = inputs(m, n, seed)
                if not torch.equal(traced(*x), model(build_graph(*x, k=knn))):
                    return None
    except Exception:  # noqa: BLE001 - any failure to trace just means the eager model
        return None
    return traced


def group_split(
    weights: str, starts: np.ndarray, ends: np.ndarray, tasks: np.ndarray
) -> np.ndarray:
    """The network's allocation of ``tasks`` among one group of robots.

    Every robot of the group knows every task of it, so the graph has infinite radii (the
    offline graph).

    Parameters
    ----------
    weights
        Shipped weights by name or a checkpoint path.
    starts, ends
        Shape ``(g, 2)``: the group's positions and depots.
    tasks
        Shape ``(k, 2)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(k,)``, int64: each task's robot, an index into the group.
    """
    from halo_vrp.policy import log_probs

    model = shipped_model(weights)
    traced = traced_network(weights, len(tasks))
    with torch.inference_mode():
        if traced is None:
            logp = log_probs(model, tasks[None], starts[None], ends[None], load_rounds=0)
        else:
            logp = traced(
                *(
                    torch.from_numpy(np.array(x[None], dtype=np.float32))
                    for x in (starts, ends, tasks)
                )
            )
        return logp[0].argmax(-1).numpy()
