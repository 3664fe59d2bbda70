"""The heterogeneous robot-task graph of the HALO network, built for a batch at once.

One builder serves every setting. Offline the graph holds the whole instance; online each
robot builds it from its local view, the robots it hears and the tasks they know, so locality
is in what goes into the graph, and inside it every robot sees every task and hears every other
robot. Graphs in a batch may hold different numbers of robots and tasks: they are padded, and
``robot_mask`` / ``task_mask`` say which rows are real.

The graph is kept dense, as boolean adjacency masks of shapes ``(B, N, N)``, ``(B, M, M)`` and
``(B, M, N)``, rather than as PyG edge lists: with ``M <= 100`` robots and ``k``-nearest task
edges the dense tensors are small, every channel is one batched matrix product, and a
prototype measured the dense form 1.5-1.8x faster than the PyG ``HeteroData`` form in training.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from halo_vrp.errors import HaloError

# Distances within this tolerance (in normalised units) count as ties for ``rho``.
_TIE = 1e-9


@dataclass(frozen=True)
class GraphBatch:
    """A padded batch of heterogeneous graphs, coordinates normalised to the unit square.

    Attributes
    ----------
    task_xy
        ``(B, N, 2)`` normalised task locations (zeros in padding).
    robot_xy, depot_xy
        ``(B, M, 2)`` normalised robot locations and their depots.
    rho
        ``(B, M)`` density feature: the fraction of the tasks robot ``i`` knows for which it is
        the nearest of the robots in its view (ties shared equally).
    task_mask, robot_mask
        ``(B, N)`` and ``(B, M)`` bool: real rows.
    task_task
        ``(B, N, N)`` bool, ``task_task[b, j, u]``: task ``u`` is one of the ``k`` nearest tasks
        of task ``j`` (``u`` sends to ``j``).
    robot_robot
        ``(B, M, M)`` bool, ``robot_robot[b, i, u]``: robots ``i != u`` exchange messages (every
        pair of real robots).
    task_robot
        ``(B, M, N)`` bool, ``task_robot[b, i, j]``: robot ``i`` sees task ``j`` (every real
        pair); task ``j`` can only be allocated to robots that see it.
    offset, scale
        ``(B, 2)`` and ``(B,)``: ``normalised = (original - offset) / scale``.
    """

    task_xy: torch.Tensor
    robot_xy: torch.Tensor
    depot_xy: torch.Tensor
    rho: torch.Tensor
    task_mask: torch.Tensor
    robot_mask: torch.Tensor
    task_task: torch.Tensor
    robot_robot: torch.Tensor
    task_robot: torch.Tensor
    offset: torch.Tensor
    scale: torch.Tensor

    @property
    def batch_size(self) -> int:
        return self.task_xy.shape[0]


def _as_tensor(x, name: str, batch: int | None = None) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        t = x.to(torch.float32)
    else:  # a copy: instance arrays are read-only
        t = torch.from_numpy(np.array(x, dtype=np.float32))
    if t.ndim != 3 or t.shape[-1] != 2:
        raise HaloError(f"{name} must have shape (B, n, 2), got {tuple(t.shape)}")
    if batch is not None and t.shape[0] != batch:
        raise HaloError(f"{name} has batch size {t.shape[0]}, expected {batch}")
    return t


def _mask(mask, b: int, rows: int) -> torch.Tensor:
    """A bool mask of real rows, ``(B, rows)``: ``mask``, or all real."""
    if mask is None:
        return torch.ones(b, rows, dtype=torch.bool)
    return torch.as_tensor(mask, dtype=torch.bool)


def _task_neighbours(tasks: torch.Tensor, tmask: torch.Tensor, kk: int) -> torch.Tensor:
    """Task-task edges ``(B, N, N)``: each real task from its ``kk`` nearest real tasks."""
    b, n, _ = tasks.shape
    task_task = torch.zeros(b, n, n, dtype=torch.bool)
    if kk > 0:
        d_tt = torch.cdist(tasks, tasks)
        pair_t = tmask[:, :, None] & tmask[:, None, :] & ~torch.eye(n, dtype=torch.bool)[None]
        d_tt = torch.where(pair_t, d_tt, torch.inf)
        val, idx = torch.topk(d_tt, kk, dim=2, largest=False)
        task_task.scatter_(2, idx, torch.isfinite(val))
    return task_task


def _nearest_shares(d_rt: torch.Tensor, rmask: torch.Tensor, task_robot: torch.Tensor):
    """``rho`` ``(B, M)``: each robot's share of the tasks it is the nearest real robot to
    (``d_rt`` ``(B, M, N)``), a tie between ``c`` robots counting ``1 / c`` to each."""
    d_real = torch.where(rmask[:, :, None], d_rt, torch.inf)  # (B, M, N)
    best = d_real.amin(dim=1, keepdim=True)  # (B, 1, N)
    ties = (d_real <= best + _TIE).sum(dim=1, keepdim=True).clamp(min=1)  # (B, 1, N)
    mine = (d_rt <= best + _TIE) & task_robot
    known = task_robot.sum(dim=2)
    return (mine.float() / ties).sum(dim=2) / known.clamp(min=1)


def build_graph(
    robots,
    depots,
    tasks,
    *,
    k: int = 8,
    robot_mask=None,
    task_mask=None,
) -> GraphBatch:
    """Build the heterogeneous graphs of a batch.

    Parameters
    ----------
    robots, depots
        ``(B, M, 2)``: robot locations and each robot's depot, in instance units.
    tasks
        ``(B, N, 2)``: the known tasks.
    k
        Each task receives edges from its ``min(k, n - 1)`` nearest other tasks.
    robot_mask, task_mask
        Optional ``(B, M)`` / ``(B, N)`` bool masks of real rows (default: all real).

    Returns
    -------
    GraphBatch
        Coordinates are translated and scaled so that each graph's real nodes fill the unit
        square along their longer side.

    Notes
    -----
    ``rho_i = |{j : i in argmin_u |l_u - t_j|}| / N``: the share of the tasks for which robot
    ``i`` is the nearest robot; a task tied between ``c`` robots counts ``1 / c`` to each.
    ``rho_i = 0`` without tasks.
    """
    robots = _as_tensor(robots, "robots")
    b, m, _ = robots.shape
    depots = _as_tensor(depots, "depots", b)
    tasks = _as_tensor(tasks, "tasks", b)
    n = tasks.shape[1]
    if depots.shape[1] != m:
        raise HaloError(f"depots has {depots.shape[1]} robots, robots has {m}")
    if k < 0:
        raise HaloError(f"k must be non-negative, got {k}")
    rmask, tmask = _mask(robot_mask, b, m), _mask(task_mask, b, n)
    if rmask.shape != (b, m) or tmask.shape != (b, n):
        raise HaloError("robot_mask / task_mask shapes do not match robots / tasks")

    # Normalisation: translate/scale the real nodes of each graph into the unit square.
    big = torch.tensor(1e30)
    pts = torch.cat([robots, depots, tasks], dim=1)
    valid = torch.cat([rmask, rmask, tmask], dim=1)[..., None]
    lo = torch.where(valid, pts, big).amin(dim=1)
    hi = torch.where(valid, pts, -big).amax(dim=1)
    side = (hi - lo).amax(dim=1)
    scale = torch.where(side > 0, side, torch.ones_like(side))
    offset = lo

    def norm(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return torch.where(mask[..., None], (x - offset[:, None]) / scale[:, None, None], 0.0)

    d_rt = torch.cdist(robots, tasks)  # (B, M, N), in original units
    eye = torch.eye(m, dtype=torch.bool)[None]
    robot_robot = rmask[:, :, None] & rmask[:, None, :] & ~eye
    task_robot = rmask[:, :, None] & tmask[:, None, :]
    task_task = _task_neighbours(tasks, tmask, min(k, n - 1))
    rho = _nearest_shares(d_rt, rmask, task_robot)

    return GraphBatch(
        task_xy=norm(tasks, tmask),
        robot_xy=norm(robots, rmask),
        depot_xy=norm(depots, rmask),
        rho=rho,
        task_mask=tmask,
        robot_mask=rmask,
        task_task=task_task,
        robot_robot=robot_robot,
        task_robot=task_robot,
        offset=offset,
        scale=scale,
    )
