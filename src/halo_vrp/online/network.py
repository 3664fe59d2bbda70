"""The allocator network as the online policies run it: shipped weights, traced, per group.

Online the network splits the tasks of a small group of robots at almost every replan, so the
per-call cost matters: the network runs traced (:func:`traced_forward`) through the same data
path as offline (:func:`halo_vrp.policy.log_probs`, without load rounds).
"""

from __future__ import annotations

import warnings
from dataclasses import fields
from functools import cache

import numpy as np
import torch

TRACED_MIN_TASKS = 2  # the traced network is used from this many tasks on (traced_forward)


@cache
def shipped_model(name: str):
    """The network ``name`` (shipped weights by name, or a checkpoint path) in eval mode."""
    from halo_vrp.solve import halo_model

    model = halo_model(name)
    model.eval()
    return model


@cache
def traced_forward(name: str):
    """``shipped_model(name)``'s forward traced by ``torch.jit.trace`` and frozen, or ``None``.

    At batch 1 the network's forward is about 600 small ops, and in eager mode Python dispatch
    is most of its ~8 ms; the frozen trace runs the same ops in 2.5x less time. The trace
    records sizes as traced values, so it holds for any robot and task count except where
    the forward branches on the task count in Python (no task; fewer than the two nearest
    neighbours of the spacing estimate): it is used from :data:`TRACED_MIN_TASKS` tasks on.
    It is checked against the eager model on shapes unlike the traced one, and not used on
    any difference or if tracing fails (some custom checkpoint). Results are bit-identical.

    Returns
    -------
    callable or None
        ``GraphBatch -> log P`` of shape ``(B, N, M)``, as ``model(g)``.
    """
    from halo_vrp.graph import GraphBatch, build_graph

    model = shipped_model(name)
    names = [f.name for f in fields(GraphBatch)]

    class _Forward(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = model

        def forward(self, *tensors):
            return self.net(GraphBatch(*tensors))

    def graph(m: int, n: int, seed: int):
        rng = np.random.default_rng(seed)
        xy = rng.random((3, m + n, 2))
        return build_graph(xy[None, 0, :m], xy[None, 1, :m], xy[None, 2, m:], k=model.config.knn)

    try:
        # the trace warns about those Python branches (the check below is what guards them),
        # and torch 2.13 calls tracing deprecated (were it gone, the eager model runs)
        with torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            sample = graph(3, 24, 0)
            traced = torch.jit.trace(
                _Forward().eval(), tuple(getattr(sample, k) for k in names), check_trace=False
            )
            traced = torch.jit.freeze(traced.eval())
            for m, n, seed in ((2, TRACED_MIN_TASKS, 1), (7, 150, 2)):
                g = graph(m, n, seed)
                if not torch.equal(traced(*(getattr(g, k) for k in names)), model(g)):
                    return None
    except Exception:  # noqa: BLE001 - any failure to trace just means the eager model
        return None
    return lambda g: traced(*(getattr(g, k) for k in names))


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
    forward = traced_forward(weights) if len(tasks) >= TRACED_MIN_TASKS else None
    with torch.inference_mode():
        logp = log_probs(
            model, tasks[None], starts[None], ends[None], load_rounds=0, forward=forward
        )
        return logp[0].argmax(-1).numpy()
