"""Reading instances (VRPLIB/TSPLIB text, ``.npz`` batches) and writing results.

VRPLIB parsing is the ``vrplib`` package's; this module maps its dictionaries to
``Instance`` and turns every failure into one ``HaloError`` line.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import vrplib

from halo_vrp.edge_weights import REFUSED_TYPES, coordinate_costs, embed, unpack_matrix
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance, check_costs
from halo_vrp.solution import Solution
from halo_vrp.vrplib_text import id_order, node_ids, split_edge_weights

if TYPE_CHECKING:  # maps import scipy's graph routines, which a plain solve never needs
    from halo_vrp.maps import Map
    from halo_vrp.solve import Result

TEXT_SUFFIXES = (".vrp", ".tsp")


def read(
    path: str | Path, num_robots: int | None = None, *, tsplib_rounding: bool = False
) -> list[Instance]:
    """Read one file into a list of instances (one for VRPLIB text or an instance npz, ``B``
    for an npz batch).

    Parameters
    ----------
    path
        A ``.vrp``/``.tsp`` file, or an ``.npz`` holding a batch (``locs`` of shape
        ``(B, n, 2)``) or one instance (``dist`` of shape ``(n, n)``; docs: file formats).
    num_robots
        Fleet size; overrides a file's ``VEHICLES`` field. Required when the file has none.
    tsplib_rounding
        ``EUC_2D`` costs rounded to the nearest integer, as TSPLIB defines them; by default
        they are float distances, as mTSPLib and the min-max literature use.
    """
    path = Path(path)
    if path.is_dir():
        raise HaloError(f"{path}: a directory, not an instance file")
    if not path.is_file():
        raise HaloError(f"{path}: no such file")
    try:
        if path.suffix == ".npz":
            return read_npz(path, num_robots)
        if path.suffix in TEXT_SUFFIXES:
            return [read_vrplib(path, num_robots, tsplib_rounding=tsplib_rounding)]
    except HaloError as exc:
        message = str(exc)
        raise HaloError(
            message if message.startswith(str(path)) else f"{path}: {message}"
        ) from None
    raise HaloError(f"{path}: unknown instance format (expected .vrp, .tsp or .npz)")


# Sections read; any other would change the problem (demands, time windows, fixed edges...).
_SECTIONS = {"node_coord", "depot", "edge_weight", "service_time", "display_data", "demand"}
_TYPES = {"TSP", "ATSP", "MTSP", "CVRP", "VRP"}


def _coords(data: dict, ids: dict, key: str, label: str, n: int | None) -> np.ndarray:
    """A coordinate section's rows ``(n, 2)`` in node-id order."""
    try:
        coords = np.asarray(data[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise HaloError(f"{label} holds a non-numeric coordinate") from None
    if coords.ndim != 2 or coords.shape[1] != 2 or len(coords) == 0:
        raise HaloError(f"{label} must hold 2-D coordinates")
    if n is not None and len(coords) != n:
        raise HaloError(f"DIMENSION is {n} but {label} holds {len(coords)} nodes")
    coords = coords[id_order(ids[key], label)]
    bad = ~np.isfinite(coords).all(axis=1)
    if bad.any():
        raise HaloError(f"node {int(np.argmax(bad)) + 1} has a non-finite coordinate")
    return coords


def _node_values(data: dict, ids: dict, key: str, label: str, n: int) -> np.ndarray:
    """A section of one number per node, ``(n,)`` in node-id order."""
    try:
        values = np.asarray(data[key], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise HaloError(f"{label} must hold one number per node") from None
    if values.shape != (n,):
        raise HaloError(f"{label} holds {values.size} values for {n} nodes")
    return values[id_order(ids[key], label)]


def read_vrplib(
    path: str | Path, num_robots: int | None = None, *, tsplib_rounding: bool = False
) -> Instance:
    """A VRPLIB/TSPLIB file, its nodes numbered ``1..n`` by the ids on their rows.

    Each node section (``NODE_COORD_SECTION``, ``SERVICE_TIME_SECTION``, ...) may list its
    nodes in any order; an id repeated, missing or outside ``1..n`` is refused.

    Costs follow ``EDGE_WEIGHT_TYPE`` (``EUC_2D`` as float distances unless
    ``tsplib_rounding``; the other coordinate types as TSPLIB or vrplib define them; ``EXPLICIT``
    from ``EDGE_WEIGHT_SECTION`` in any of TSPLIB's layouts); a type or section that would
    change the problem and cannot be honoured is refused. ``SERVICE_TIME_SECTION`` (or one
    ``SERVICE_TIME`` for every task) gives service times. Positions come from
    ``NODE_COORD_SECTION`` or ``DISPLAY_DATA_SECTION``, else from an embedding of the matrix.
    Depots come from ``DEPOT_SECTION`` (a file without one uses its first node); robot ``i``
    starts at depot ``i mod K``.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise HaloError(f"cannot read the file ({type(exc).__name__})") from None
    text, weights = split_edge_weights(text)
    try:
        data = vrplib.parse.parse_vrplib(text, compute_edge_weights=False)
    except Exception as exc:  # vrplib raises many types on malformed text
        raise HaloError(f"malformed VRPLIB file ({type(exc).__name__}: {exc})") from None
    ids = node_ids(text)
    _refuse_what_changes_the_problem(data)
    coords, costs, n = _costs(data, ids, weights, tsplib_rounding)
    embedded = coords is None
    if embedded:
        coords = embed(costs)
    if "demand" in data and np.ndim(data["demand"]) == 1:  # zeros: only its ids matter
        _node_values(data, ids, "demand", "DEMAND_SECTION", n)
    depot = np.atleast_1d(np.asarray(data.get("depot", [0]), dtype=np.int64))
    if len(depot) == 0 or depot.min() < 0 or depot.max() >= n:
        shown = (depot + 1).tolist()
        raise HaloError(f"unknown depot id in DEPOT_SECTION {shown} (nodes are 1..{n})")
    if len(np.unique(depot)) != len(depot):
        raise HaloError("DEPOT_SECTION lists a depot twice")
    service = None
    if "service_time" in data:
        if np.ndim(data["service_time"]) == 0:  # the SERVICE_TIME field: one for every task
            service = np.full(n, float(data["service_time"]))
            service[depot] = 0.0
        else:
            service = _node_values(data, ids, "service_time", "SERVICE_TIME_SECTION", n)
    if num_robots is None:
        if "vehicles" not in data:
            raise HaloError("no VEHICLES field; give the number of robots (--robots)")
        num_robots = data["vehicles"]
    fields = {"costs": costs, "service": service, "embedded": embedded}
    return _from_nodes(path.stem, np.arange(1, n + 1), coords, depot, num_robots, **fields)


def _refuse_what_changes_the_problem(data: dict) -> None:
    """One ``HaloError`` for a type, section or limit that min-max routing cannot honour."""
    problem = str(data.get("type", "TSP")).upper()
    if problem not in _TYPES:
        raise HaloError(f"TYPE {problem} is not supported (min-max routing reads {sorted(_TYPES)})")
    for key, value in data.items():
        if key not in _SECTIONS and isinstance(value, list | np.ndarray):
            raise HaloError(f"{key.upper()}_SECTION is not supported (it would change the problem)")
    for key in ("distance", "capacity") if "demand" in data else ("distance",):
        if key in data:
            raise HaloError(f"{key.upper()} limits are not supported (min-max routing has none)")
    if "demand" in data and np.any(np.asarray(data["demand"], dtype=float) != 0):
        raise HaloError("DEMAND_SECTION with demands is not supported (no capacities here)")


def _costs(data: dict, ids: dict, weights, tsplib_rounding: bool) -> tuple:
    """The file's coordinates ``(n, 2)`` (``None`` without any), checked costs ``(n, n)``
    (``None``: float Euclidean) and node count ``n``."""
    kind = str(data.get("edge_weight_type", "EUC_2D")).upper()
    if kind in REFUSED_TYPES:  # before the coordinates, which may be 3-D
        raise HaloError(f"EDGE_WEIGHT_TYPE {kind} ({REFUSED_TYPES[kind]}) is not supported")
    n = data.get("dimension")
    n = None if n is None else int(n)
    coords = None
    for key, label in (
        ("node_coord", "NODE_COORD_SECTION"),
        ("display_data", "DISPLAY_DATA_SECTION"),
    ):
        if key in data:
            coords = _coords(data, ids, key, label, n)
            break
    n = len(coords) if n is None and coords is not None else n
    if kind == "EXPLICIT":
        if weights is None:
            raise HaloError("EDGE_WEIGHT_TYPE EXPLICIT needs an EDGE_WEIGHT_SECTION")
        if n is None:
            raise HaloError("EDGE_WEIGHT_TYPE EXPLICIT needs a DIMENSION")
        fmt = data.get("edge_weight_format")
        costs = unpack_matrix(None if fmt is None else str(fmt).upper(), weights, n)
    else:
        if weights is not None:
            raise HaloError(f"an EDGE_WEIGHT_SECTION needs EDGE_WEIGHT_TYPE EXPLICIT, not {kind}")
        if "node_coord" not in data:
            raise HaloError(f"EDGE_WEIGHT_TYPE {kind} needs a NODE_COORD_SECTION")
        costs = coordinate_costs(kind, coords, tsplib_rounding)
    if costs is not None:
        costs = check_costs(costs, np.arange(1, n + 1))  # before an embedding reads it
    return coords, costs, n


def _from_nodes(name, ids, coords, depot, num_robots, costs, service, **fields) -> Instance:
    """An instance of a file's nodes: ids ``(n,)``, positions ``(n, 2)``, the depots' rows,
    costs ``(n, n)`` or ``None`` and service ``(n,)`` or ``None`` in the file's node order."""
    is_task = np.ones(len(ids), dtype=bool)
    is_task[depot] = False
    if service is not None:
        if np.any(service[depot] != 0):
            bad = ids[depot][service[depot] != 0][0]
            raise HaloError(f"the service times give depot {bad} a service time (tasks only)")
        service = service[is_task]
    order = np.concatenate([depot, np.flatnonzero(is_task)])
    return Instance(
        coords[is_task],
        coords[depot],
        num_robots,
        name=name,
        task_ids=ids[is_task],
        depot_ids=ids[depot],
        costs=None if costs is None else costs[np.ix_(order, order)],
        service=service,
        **fields,
    )


def read_npz(path: str | Path, num_robots: int | None) -> list[Instance]:
    """An npz batch (``locs`` (B, n, 2): ``locs[b, 0]`` the depot, the rest tasks) or one
    instance (``dist`` (n, n); docs: file formats). Node id = row."""
    path = Path(path)
    try:
        with np.load(path) as data:
            arrays = {key: np.asarray(data[key]) for key in data.files}
    except Exception as exc:
        raise HaloError(f"not a readable npz file ({type(exc).__name__})") from None
    if "dist" in arrays:
        return [_npz_instance(path, arrays, num_robots)]
    if "locs" not in arrays:
        raise HaloError("no 'locs' array (a batch, shape (B, n, 2)) and no 'dist' (one instance)")
    if num_robots is None:
        raise HaloError("an npz batch has no fleet size; give the number of robots")
    try:
        locs = arrays["locs"].astype(np.float64)
    except (TypeError, ValueError):
        raise HaloError("'locs' is not numeric") from None
    if locs.ndim != 3 or locs.shape[2] != 2 or locs.shape[1] < 1:
        raise HaloError(f"'locs' must have shape (B, n, 2), got {locs.shape}")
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


def _npz_instance(path: Path, arrays: dict, num_robots: int | None) -> Instance:
    """One instance of an npz: ``dist`` (n, n) and optional ``locs`` (n, 2), ``depots``
    (node rows, default ``[0]``), ``service`` (n,), ``speeds`` (M,), ``vehicles``."""
    try:
        dist = arrays["dist"].astype(np.float64)
        depots = np.atleast_1d(arrays.get("depots", np.zeros(1, np.int64))).astype(np.int64)
    except (TypeError, ValueError):
        raise HaloError("'dist' and 'depots' must be numeric") from None
    if dist.ndim != 2 or dist.shape[0] != dist.shape[1] or len(dist) == 0:
        raise HaloError(f"'dist' must be a square matrix, got shape {dist.shape}")
    n = len(dist)
    if len(depots) == 0 or depots.min() < 0 or depots.max() >= n or len(set(depots)) != len(depots):
        raise HaloError(f"'depots' must list distinct node rows in 0..{n - 1}")
    dist = check_costs(dist, np.arange(n))  # before an embedding reads it
    embedded = "locs" not in arrays
    coords = embed(dist) if embedded else arrays["locs"]
    if np.shape(coords) != (n, 2):
        raise HaloError(f"'locs' must have shape ({n}, 2) beside 'dist', got {np.shape(coords)}")
    service = arrays.get("service")
    if service is not None and np.shape(service) != (n,):
        raise HaloError(f"'service' must have shape ({n},), got {np.shape(service)}")
    if num_robots is None:
        if "vehicles" in arrays:
            num_robots = int(arrays["vehicles"])
        elif "speeds" in arrays:
            num_robots = len(np.atleast_1d(arrays["speeds"]))
        else:
            raise HaloError("no 'vehicles' or 'speeds' array; give the number of robots (--robots)")
    fields = {"speeds": arrays.get("speeds"), "embedded": embedded}
    return _from_nodes(path.stem, np.arange(n), coords, depots, num_robots, dist, service, **fields)


def write_vrplib(path: str | Path, instance: Instance, *, explicit: bool = False) -> None:
    """Write an instance as VRPLIB text (depots first), readable by ``read_vrplib``.

    A Euclidean instance is written as ``EUC_2D`` coordinates, or with ``explicit`` as an
    ``EXPLICIT FULL_MATRIX`` of its float distances beside them; an instance with a cost
    matrix always as the matrix (with coordinates unless its positions are an embedding), and
    service times as ``SERVICE_TIME_SECTION``. VRPLIB has no field for robot speeds.
    """
    if instance.speeds is not None:
        raise HaloError("VRPLIB has no field for robot speeds; write the instance as .npz")
    coords = np.concatenate([instance.depots, instance.tasks])
    n = len(coords)
    data = {
        "NAME": instance.name,
        "COMMENT": "min-max multi-robot routing instance (halo-vrp)",
        "TYPE": "MTSP",
        "DIMENSION": n,
        "VEHICLES": instance.num_robots,
    }
    if explicit or not instance.euclidean:
        data["EDGE_WEIGHT_TYPE"] = "EXPLICIT"
        data["EDGE_WEIGHT_FORMAT"] = "FULL_MATRIX"
        data["EDGE_WEIGHT_SECTION"] = instance.travel_matrix()
    else:
        data["EDGE_WEIGHT_TYPE"] = "EUC_2D"
    if not instance.embedded:
        data["NODE_COORD_SECTION"] = coords  # vrplib numbers the rows from 1
    if instance.service is not None:
        data["SERVICE_TIME_SECTION"] = np.concatenate(
            [np.zeros(len(instance.depots)), instance.service]
        )
    data["DEPOT_SECTION"] = np.arange(1, len(instance.depots) + 1)
    _write_text(path, vrplib.write_instance, data)


def write_npz(path: str | Path, instances: list[Instance], on_map: Map | None = None) -> None:
    """Write Euclidean single-depot instances of equal size as an npz batch (``locs``, node 0
    the depot), or one instance with costs, service times or speeds in the instance layout
    (``dist``; read by ``read_npz``), with the map it lies on (``read_map``)."""
    if on_map is not None and len(instances) != 1:
        raise HaloError("a map goes with one instance")
    if len(instances) == 1 and (not instances[0].euclidean or instances[0].timed or on_map):
        inst = instances[0]
        arrays = {
            "dist": inst.travel_matrix(),
            "depots": np.arange(len(inst.depots)),
            "vehicles": inst.num_robots,
            "service": np.concatenate([np.zeros(len(inst.depots)), inst.service_times]),
            "speeds": inst.robot_speeds,
        }
        if not inst.embedded:
            arrays["locs"] = np.concatenate([inst.depots, inst.tasks])
        if on_map is not None:
            arrays |= {f"map_{key}": getattr(on_map, key) for key in _MAP_FIELDS}
            if on_map.blocked is not None:
                arrays |= {"map_blocked": on_map.blocked, "map_cell": on_map.cell}
        np.savez(path, **arrays)
        return
    if any(not inst.euclidean or inst.timed for inst in instances):
        raise HaloError("an npz batch holds Euclidean instances only; write one instance per file")
    if any(len(inst.depots) != 1 for inst in instances):
        raise HaloError("an npz batch holds single-depot instances only")
    if len({inst.num_tasks for inst in instances}) != 1:
        raise HaloError("an npz batch needs instances of equal size")
    locs = np.stack([np.concatenate([inst.depots, inst.tasks]) for inst in instances])
    np.savez(path, locs=locs)


_MAP_FIELDS = ("xy", "edges", "weights", "nodes")


def read_map(path: str | Path) -> Map | None:
    """The map an instance npz was made on (``halo_vrp.maps.map_instance``), or ``None``."""
    from halo_vrp.maps import Map

    path = Path(path)
    if path.suffix != ".npz":
        return None
    with np.load(path) as data:
        if "map_nodes" not in data.files:
            return None
        fields = {key: data[f"map_{key}"] for key in _MAP_FIELDS}
        if "map_blocked" in data.files:
            fields |= {"blocked": data["map_blocked"], "cell": float(data["map_cell"])}
    return Map(**fields)


def write_json(path: str | Path, result: Result) -> None:
    """The solve JSON of a solve's result (docs: file formats)."""
    Path(path).write_text(json.dumps(result.to_dict(), indent=2) + "\n")


def write_sol(path: str | Path, solution: Solution) -> None:
    """A VRPLIB ``.sol``: one ``Route #k`` line per non-empty route, node ids of the input."""
    routes = [solution.instance.task_ids[r].tolist() for r in solution.routes if len(r)]
    _write_text(path, vrplib.write_solution, routes, {"Cost": round(solution.makespan(), 6)})


def _write_text(path, writer, *args) -> None:
    try:
        writer(path, *args)
    except OSError as exc:
        raise HaloError(f"{path}: cannot write ({exc.strerror})") from None
