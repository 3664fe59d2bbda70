"""The network's side of decoding, in torch: ``log P`` for training and online, and the offline
decode (``halo_vrp.allocator.decode``) of a torch model.

``log_probs`` runs the network with load feedback (``halo_vrp.allocator.decode.load_prices``) over
batches of padded graphs with views; ``allocate`` decodes one instance with a ``HaloNet``
(a checkpoint, or a network under study), the way ``halo_vrp.allocator.exported`` decodes with a
shipped network's ONNX export.
"""

from __future__ import annotations

import numpy as np
import torch

from halo_vrp.allocator.decode import LOAD_ROUNDS, Scores, decode, default_router, load_prices
from halo_vrp.allocator.graph import build_graph
from halo_vrp.allocator.model import HaloNet, masked_log_softmax
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.routing.base import Router, route_allocation
from halo_vrp.solution import Solution


def load_feedback(
    u: torch.Tensor,
    task_xy,
    robot_xy,
    depot_xy,
    view: torch.Tensor | None = None,
    robot_mask: torch.Tensor | None = None,
    rounds: int = LOAD_ROUNDS,
) -> torch.Tensor:
    """Scores ``u`` (B, N, M) less the prices of ``rounds`` load-feedback rounds, the best
    round's (``halo_vrp.allocator.decode.load_prices``, whose arguments these are, as tensors)."""
    prices = load_prices(
        u.detach().numpy(),
        *(torch.as_tensor(t).detach().double().numpy() for t in (task_xy, robot_xy, depot_xy)),
        None if view is None else view.numpy(),
        None if robot_mask is None else robot_mask.numpy(),
        rounds,
    )
    return u - torch.from_numpy(prices).to(u.dtype)


def log_probs(
    model: HaloNet,
    tasks,
    starts,
    ends,
    anchor_shift: torch.Tensor | None = None,
    *,
    load_rounds: int = LOAD_ROUNDS,
    forward=None,
) -> torch.Tensor:
    """``log P`` (B, N, M) of a batch of instances, every robot seeing every task.

    ``tasks`` (B, N, 2), ``starts`` / ``ends`` (B, M, 2) in instance units; ``anchor_shift`` (B,)
    turns the anchors (``halo_vrp.allocator.anchors.robot_anchors``); ``load_rounds``: rounds of
    load feedback (0: the network alone); ``forward``: a callable ``GraphBatch -> log P`` run
    instead of ``model`` (e.g. a traced copy of it), for ``load_rounds = 0`` only.
    """
    if load_rounds < 0:
        raise HaloError(f"load_rounds must be non-negative, got {load_rounds}")
    if forward is not None and load_rounds:
        raise HaloError("a custom forward computes log P: it takes no load rounds")
    g = build_graph(starts, ends, tasks, k=model.config.knn)
    if not load_rounds:
        return model(g, anchor_shift) if forward is None else forward(g)
    view = g.task_robot.transpose(1, 2)
    u = model.scores(g, anchor_shift)
    u = load_feedback(u, g.task_xy, g.robot_xy, g.depot_xy, view, g.robot_mask, load_rounds)
    return masked_log_softmax(u, g)


def sample_assignments(
    logp: torch.Tensor, samples: int, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``samples`` allocations per graph drawn from ``log P`` (B, N, M): shape (B, K, N)."""
    b, n, m = logp.shape
    if n == 0:
        return torch.zeros(b, samples, 0, dtype=torch.long)
    probs = logp.detach().exp().reshape(b * n, m)
    draws = torch.multinomial(probs, samples, replacement=True, generator=generator)
    return draws.reshape(b, n, samples).transpose(1, 2)


@torch.inference_mode()
def greedy_lengths(model: HaloNet, tasks, starts, ends, router: Router | None = None) -> np.ndarray:
    """Route lengths (B, M) of the network's greedy allocations (no load feedback) of a batch
    of equal-size instances: what training validates and baselines against."""
    router = router or default_router()
    was = model.training
    model.eval()
    logp = log_probs(model, tasks, starts, ends, load_rounds=0)
    model.train(was)
    assign = logp.argmax(-1).numpy()
    lengths, _ = route_allocation(
        router, np.asarray(tasks, float), assign, np.asarray(starts, float), np.asarray(ends, float)
    )
    return lengths


def torch_scores(model: HaloNet) -> Scores:
    """``model``'s scores as ``halo_vrp.allocator.decode`` takes them: numpy in, ``u`` (T, N, M)
    out."""

    @torch.inference_mode()
    def scores(starts, ends, tasks, shift) -> np.ndarray:
        model.eval()
        g = build_graph(starts, ends, tasks, k=model.config.knn)
        return model.scores(g, torch.from_numpy(shift)).numpy()

    return scores


def allocate(
    model: HaloNet,
    instance: Instance,
    turns: int | None = None,
    samples: int = 0,
    seed: int = 0,
    router: Router | None = None,
    load_rounds: int = LOAD_ROUNDS,
) -> Solution:
    """Allocate and route one instance with ``model`` (e.g. ``load_network``'s): the best of its
    allocations under ``turns`` turns of its anchors (``halo_vrp.allocator.decode.decode``, whose
    parameters these are)."""
    return decode(
        instance,
        torch_scores(model),
        turns=turns,
        anchored=model.config.symmetry != "none",
        samples=samples,
        seed=seed,
        router=router,
        load_rounds=load_rounds,
    )
