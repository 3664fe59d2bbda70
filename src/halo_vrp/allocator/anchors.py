"""Robot anchors: the symmetry breaker of the default network, and the sweep's cost estimate.

With one depot every robot is the same input to a graph network, so its policy is uniform
(docs: design decisions). Each robot gets an anchor angle around the fleet centroid instead: a
quantile of the task angles weighted by each task's estimated share of a route, the way a sweep
cuts sectors of equal cost.
"""

from __future__ import annotations

import math

import torch

from halo_vrp.allocator.graph import GraphBatch


def angle(v: torch.Tensor) -> torch.Tensor:
    """Angle in ``[0, 2 pi)`` of vectors ``(..., 2)``."""
    return torch.remainder(torch.atan2(v[..., 1], v[..., 0]), 2 * math.pi)


def robot_anchors(
    g: GraphBatch,
    mode: str,
    shift: torch.Tensor | None = None,
    spacing: torch.Tensor | None = None,
) -> torch.Tensor:
    """Symmetry-breaking angle ``phi`` of each robot, shape ``(B, M)`` (see ModelConfig).

    ``shift`` (B,) in ``[0, 1)`` replaces the ``1/2`` of ``(rank_i + 1/2) / M``: it turns every
    anchor by the same fraction of a sector (of the task mass, for ``mass``), the way a sweep
    tries several starting angles. Training always uses ``1/2``. With a graph of batch 1,
    ``shift`` (T,) gives the ``T`` turns of its anchors, shape ``(T, M)``. ``spacing``:
    ``task_spacing`` of ``g`` when the caller has it already.
    """
    rmask, tmask = g.robot_mask, g.task_mask
    if shift is not None and shift.shape[0] != rmask.shape[0]:  # turns of one graph
        rmask, tmask = rmask.expand(shift.shape[0], -1), tmask.expand(shift.shape[0], -1)
    m_real = rmask.sum(1, keepdim=True).clamp(min=1)
    centre = (g.robot_xy * rmask[..., None]).sum(1, keepdim=True) / m_real[..., None]
    off = g.robot_xy - centre
    key = torch.where(off.norm(dim=-1) > 1e-6, angle(off), -1.0)
    key = torch.where(rmask, key, 10.0)  # padding last
    m = key.shape[1]
    order = torch.argsort(key + torch.arange(m) * 1e-7, dim=1, stable=True)
    rank = torch.argsort(order, dim=1).float()
    off_q = 0.5 if shift is None else shift.to(rank.dtype)[:, None]
    q = (rank + off_q) / m_real
    if mode == "index":
        return 2 * math.pi * q
    theta = torch.where(tmask, angle(g.task_xy - centre), 10.0)  # (B, N)
    theta, by_angle = torch.sort(theta, dim=1)
    n_real = tmask.sum(1, keepdim=True)
    if theta.shape[1] == 0:
        return 2 * math.pi * q
    if mode == "cost":
        # centre has the turns' batch, so the shares do too
        weight = torch.gather(route_share(g, centre, spacing), 1, by_angle)  # (B, N), padding 0
        mid = weight.cumsum(1) - 0.5 * weight  # a task sits where its middle falls
        frac = mid / weight.sum(1, keepdim=True).clamp(min=1e-12)
        idx = torch.searchsorted(frac.contiguous(), q.contiguous())
    else:
        idx = (q * n_real).floor().long()
    idx = idx.clamp(max=(n_real - 1).clamp(min=0))
    phi = torch.gather(theta, 1, idx.clamp(min=0))
    return torch.where(n_real > 0, phi, 2 * math.pi * q)


def route_share(
    g: GraphBatch, centre: torch.Tensor, spacing: torch.Tensor | None = None
) -> torch.Tensor:
    """Each task's estimated share of a route, shape ``(B, N)``, 0 for padding.

    The sweep construction's estimate (``halo_vrp.baselines.sweep``): the mean distance to
    the two nearest tasks (the cost of visiting it among its neighbours) plus ``2 M / N`` times
    its distance from ``centre`` (B, 1, 2) (its share of the trip out and back).
    """
    tmask = g.task_mask
    n_real = tmask.sum(1, keepdim=True).clamp(min=1)
    m_real = g.robot_mask.sum(1, keepdim=True).clamp(min=1)
    spacing = task_spacing(g) if spacing is None else spacing
    radial = (g.task_xy - centre).norm(dim=-1)
    share = spacing + 2.0 * radial * m_real / n_real + 1e-9
    return torch.where(tmask, share, 0.0)


def _task_neighbours(g: GraphBatch, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Each task's ``k`` nearest other tasks, nearest first: distances and indices (B, N, <=k).

    A missing neighbour (padding, or fewer than ``k`` other tasks) has distance ``inf``.
    """
    tmask = g.task_mask
    n = tmask.shape[1]
    far = ~(tmask[:, None, :] & tmask[:, :, None]) | torch.eye(n, dtype=torch.bool)[None]
    d = torch.cdist(g.task_xy, g.task_xy).masked_fill(far, math.inf)
    near = d.topk(min(k, n), dim=-1, largest=False)
    return near.values, near.indices


def task_spacing(g: GraphBatch) -> torch.Tensor:
    """Mean distance of each task to its two nearest tasks, shape ``(B, N)``, 0 for padding."""
    near = _task_neighbours(g, 2)[0]  # (B, N, <=2)
    spacing = torch.where(near.isfinite(), near, 0.0).sum(-1) / near.isfinite().sum(-1).clamp(min=1)
    return torch.where(g.task_mask, spacing, 0.0)
