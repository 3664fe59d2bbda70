"""Data-parallel training over ``torch.distributed``: who this process is, and what it shares.

A run launched by ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) joins a process group,
gloo on the CPU and nccl on CUDA; each rank draws its own share of the batch, gradients are
averaged by ``DistributedDataParallel``, and rank 0 alone validates,
logs and writes files. A single process (no ``torchrun``, or ``torchrun`` with one process)
joins no group and trains exactly as before.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from typing import TypeVar

import torch
import torch.distributed as tdist

from halo_vrp.errors import HaloError

DEVICES = ("cpu", "cuda")
T = TypeVar("T")


def default_device() -> str:
    """``cuda`` when a GPU is visible, else ``cpu``."""
    return "cuda" if torch.cuda.is_available() else "cpu"


@dataclass(frozen=True)
class Place:
    """This process's place in the run: ``rank`` of ``size`` processes, computing on
    ``device`` (``cpu`` or ``cuda:<local rank>``)."""

    rank: int = 0
    size: int = 1
    device: str = "cpu"

    @property
    def is_main(self) -> bool:
        """Rank 0: the process that validates, logs and writes."""
        return self.rank == 0

    @property
    def kind(self) -> str:
        """``cpu`` or ``cuda``: the device without its index."""
        return self.device.split(":")[0]

    @property
    def distributed(self) -> bool:
        return self.size > 1

    def share(self, batch_size: int) -> int:
        """This rank's instances per step: the global batch split evenly across ranks."""
        if batch_size % self.size:
            raise HaloError(
                f"batch_size {batch_size} does not split over {self.size} processes: "
                "give a multiple of the process count"
            )
        return batch_size // self.size

    def seed(self, seed: int, step: int) -> list[int]:
        """The entropy of ``step``'s generator: ``[seed, step]`` for one process (the
        single-process run, unchanged), ``[seed, step, rank]`` for each rank of several."""
        return [seed, step, self.rank] if self.distributed else [seed, step]

    def from_main(self, make: Callable[[], T]) -> T:
        """``make()`` run on rank 0 and its value sent to every rank (picklable values only).

        A ``HaloError`` raised on rank 0 is raised on every rank, so all of them stop
        with the same message instead of waiting on a collective forever.
        """
        if not self.distributed:
            return make()
        box: list = [None]
        if self.is_main:
            try:
                box[0] = ("ok", make())
            except HaloError as err:
                box[0] = ("error", str(err))
        tdist.broadcast_object_list(box, src=0)
        kind, value = box[0]
        if kind == "error":
            raise HaloError(value)
        return value

    def mean(self, values: list[float]) -> list[float]:
        """Each value averaged over the ranks (every rank calls this at the same point)."""
        if not self.distributed:
            return list(values)
        t = torch.tensor(values, dtype=torch.float64, device=self.device)
        tdist.all_reduce(t)
        return (t / self.size).tolist()

    def barrier(self) -> None:
        if self.distributed:
            tdist.barrier()


def current_place(device: str | None = None) -> Place:
    """The ``Place`` of the initialised process group (one process when there is none)."""
    device = device or default_device()
    if device not in DEVICES:
        raise HaloError(f"unknown device {device!r}; choose from {DEVICES}")
    if device == "cuda" and not torch.cuda.is_available():
        raise HaloError("--device cuda: no CUDA device is visible (this torch build or machine)")
    if not (tdist.is_available() and tdist.is_initialized()):
        return Place(device="cuda:0" if device == "cuda" else "cpu")
    rank, size = tdist.get_rank(), tdist.get_world_size()
    if device == "cuda":
        local = int(os.environ.get("LOCAL_RANK", rank % torch.cuda.device_count()))
        return Place(rank, size, f"cuda:{local}")
    return Place(rank, size, "cpu")


@contextmanager
def process_group(device: str | None = None) -> Iterator[Place]:
    """Join the process group ``torchrun`` describes in the environment (``WORLD_SIZE``,
    ``RANK``, ``MASTER_ADDR``, ...) for the duration of the block; without it, or with one
    process, join nothing. Yields this process's ``Place``."""
    device = device or default_device()
    size = int(os.environ.get("WORLD_SIZE", "1"))
    if size <= 1 or (tdist.is_available() and tdist.is_initialized()):
        yield current_place(device)
        return
    if not tdist.is_available():
        raise HaloError("this torch build has no torch.distributed: cannot train on several ranks")
    backend = "nccl" if device == "cuda" else "gloo"
    if device == "cuda":
        if not torch.cuda.is_available():
            raise HaloError("--device cuda: no CUDA device is visible")
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    tdist.init_process_group(backend)
    try:
        yield current_place(device)
    finally:
        tdist.destroy_process_group()


def wrap(model: torch.nn.Module, place: Place) -> torch.nn.Module:
    """``model`` on ``place.device``, inside ``DistributedDataParallel`` when there are
    several ranks (which also copies rank 0's weights to every rank)."""
    model = model.to(place.device)
    if not place.distributed:
        return model
    from torch.nn.parallel import DistributedDataParallel

    ids = [torch.device(place.device).index] if place.device.startswith("cuda") else None
    return DistributedDataParallel(model, device_ids=ids)


def unwrap(model: torch.nn.Module) -> torch.nn.Module:
    """The network inside a ``DistributedDataParallel`` wrapper (``model`` itself if
    none): the object with ``config``, ``scores`` and the state dict without ``module.``."""
    return getattr(model, "module", model)


def on_device(g, device: str):
    """A copy of the dataclass ``g`` (a ``GraphBatch``) with every
    tensor moved to ``device`` (``g`` itself on the CPU)."""
    if device == "cpu":
        return g
    return replace(g, **{f.name: getattr(g, f.name).to(device) for f in fields(g)})
