"""Reading instances (VRPLIB/TSPLIB text, ``.npz`` batches) and writing results.

VRPLIB parsing is the ``vrplib`` package's; this module maps its dictionaries to
:class:`~halo_vrp.instance.Instance` and turns every failure into one :class:`HaloError` line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import vrplib

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution

TEXT_SUFFIXES = (".vrp", ".tsp")


def read(path: str | Path, num_robots: int | None = None) -> list[Instance]:
    """Read one file into a list of instances (one for VRPLIB text, ``B`` for an npz batch).

    Parameters
    ----------
    path
        A ``.vrp``/``.tsp`` file or an ``.npz`` with ``locs`` of shape ``(B, n, 2)``.
    num_robots
        Fleet size; overrides a file's ``VEHICLES`` field. Required when the file has none.
    """
    path = Path(path)
    if not path.is_file():
        raise HaloError(f"{path}: no such file")
    if path.suffix == ".npz":
        return read_npz(path, num_robots)
    if path.suffix in TEXT_SUFFIXES:
        return [read_vrplib(path, num_robots)]
    raise HaloError(f"{path}: unknown instance format (expected .vrp, .tsp or .npz)")


def read_vrplib(path: str | Path, num_robots: int | None = None) -> Instance:
    """A VRPLIB/TSPLIB file: node ``i`` of ``NODE_COORD_SECTION`` gets id ``i + 1``.

    Depots come from ``DEPOT_SECTION`` (a file without one uses its first node); robot ``i``
    starts at depot ``i mod K``.
    """
    path = Path(path)
    try:
        data = vrplib.read_instance(path, compute_edge_weights=False)
    except Exception as exc:  # vrplib raises many types on malformed text
        raise HaloError(f"{path}: malformed VRPLIB file ({type(exc).__name__}: {exc})") from None
    if "node_coord" not in data:
        raise HaloError(f"{path}: no NODE_COORD_SECTION (only coordinate instances are supported)")
    try:
        coords = np.asarray(data["node_coord"], dtype=np.float64)
    except (TypeError, ValueError):
        raise HaloError(f"{path}: NODE_COORD_SECTION holds a non-numeric coordinate") from None
    if coords.ndim != 2 or coords.shape[1] != 2 or len(coords) == 0:
        raise HaloError(f"{path}: NODE_COORD_SECTION must hold 2-D coordinates")
    dim = data.get("dimension", len(coords))
    if dim != len(coords):
        raise HaloError(f"{path}: DIMENSION is {dim} but {len(coords)} coordinates were read")
    bad = ~np.isfinite(coords).all(axis=1)
    if bad.any():
        raise HaloError(f"{path}: node {int(np.argmax(bad)) + 1} has a non-finite coordinate")
    depot = np.atleast_1d(np.asarray(data.get("depot", [0]), dtype=np.int64))
    if len(depot) == 0 or depot.min() < 0 or depot.max() >= len(coords):
        shown = (depot + 1).tolist()
        raise HaloError(
            f"{path}: unknown depot id in DEPOT_SECTION {shown} (nodes are 1..{len(coords)})"
        )
    if len(np.unique(depot)) != len(depot):
        raise HaloError(f"{path}: DEPOT_SECTION lists a depot twice")
    if num_robots is None:
        if "vehicles" not in data:
            raise HaloError(f"{path}: no VEHICLES field; give the number of robots (--robots)")
        num_robots = data["vehicles"]
    is_task = np.ones(len(coords), dtype=bool)
    is_task[depot] = False
    ids = np.arange(1, len(coords) + 1)
    return Instance(
        coords[is_task],
        coords[depot],
        num_robots,
        name=path.stem,
        task_ids=ids[is_task],
        depot_ids=ids[depot],
    )


def read_npz(path: str | Path, num_robots: int | None) -> list[Instance]:
    """An npz batch: ``locs[b, 0]`` is the depot, ``locs[b, 1:]`` the tasks (node id = row)."""
    path = Path(path)
    if num_robots is None:
        raise HaloError(f"{path}: an npz batch has no fleet size; give the number of robots")
    try:
        with np.load(path) as data:
            if "locs" not in data:
                raise HaloError(f"{path}: no 'locs' array (expected shape (B, n, 2))")
            locs = np.asarray(data["locs"], dtype=np.float64)
    except HaloError:
        raise
    except Exception as exc:
        raise HaloError(f"{path}: not a readable npz file ({type(exc).__name__})") from None
    if locs.ndim != 3 or locs.shape[2] != 2 or locs.shape[1] < 1:
        raise HaloError(f"{path}: 'locs' must have shape (B, n, 2), got {locs.shape}")
    ids = np.arange(locs.shape[1])
    return [
        Instance(
            loc[1:],
            loc[:1],
            num_robots,
            name=f"{path.stem}_{b}",
            task_ids=ids[1:],
            depot_ids=ids[:1],
        )
        for b, loc in enumerate(locs)
    ]


def write_vrplib(path: str | Path, instance: Instance) -> None:
    """Write an instance as VRPLIB text (depots first), readable by :func:`read_vrplib`."""
    coords = np.concatenate([instance.depots, instance.tasks])
    data = {
        "NAME": instance.name,
        "COMMENT": "min-max multi-robot routing instance (halo-vrp)",
        "TYPE": "MTSP",
        "DIMENSION": len(coords),
        "VEHICLES": instance.num_robots,
        "EDGE_WEIGHT_TYPE": "EUC_2D",
        "NODE_COORD_SECTION": coords,  # vrplib numbers the rows from 1
        "DEPOT_SECTION": np.arange(1, len(instance.depots) + 1),
    }
    _write_text(path, vrplib.write_instance, data)


def write_npz(path: str | Path, instances: list[Instance]) -> None:
    """Write single-depot instances of equal size as an npz batch (``locs``, node 0 = depot)."""
    if any(len(inst.depots) != 1 for inst in instances):
        raise HaloError("an npz batch holds single-depot instances only")
    if len({inst.num_tasks for inst in instances}) != 1:
        raise HaloError("an npz batch needs instances of equal size")
    locs = np.stack([np.concatenate([inst.depots, inst.tasks]) for inst in instances])
    np.savez(path, locs=locs)


def write_json(path: str | Path, solution: Solution) -> None:
    """The solve JSON (docs: file formats)."""
    Path(path).write_text(json.dumps(solution.to_dict(), indent=2) + "\n")


def write_sol(path: str | Path, solution: Solution) -> None:
    """A VRPLIB ``.sol``: one ``Route #k`` line per non-empty route, node ids of the input."""
    routes = [solution.instance.task_ids[r].tolist() for r in solution.routes if len(r)]
    _write_text(path, vrplib.write_solution, routes, {"Cost": round(solution.makespan(), 6)})


def _write_text(path, writer, *args) -> None:
    try:
        writer(path, *args)
    except OSError as exc:
        raise HaloError(f"{path}: cannot write ({exc.strerror})") from None
