"""The allocator network as the online policies run it: shipped weights, traced, per group.

Online the network splits the tasks of a small group of robots at almost every replan, so the
per-call cost matters: the graph builder and the network run as one trace
(``halo_vrp.allocator.traced.traced_log_probs``) of what ``halo_vrp.allocator.policy.log_probs``
runs without load rounds.
"""

from __future__ import annotations

import numpy as np
import torch

from halo_vrp.allocator.model import load_network
from halo_vrp.allocator.traced import traced_log_probs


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
    from halo_vrp.allocator.policy import log_probs

    model = load_network(weights)
    traced = traced_log_probs(weights, len(tasks))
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
