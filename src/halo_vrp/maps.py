"""Maps to instances: an occupancy grid (a warehouse with shelves) or a road graph, its
shortest paths between depots and tasks as the instance's cost matrix.

A ``Map`` is a weighted directed graph with a position per vertex; a grid is the graph of
its free cells. Shortest paths are ``scipy.sparse.csgraph``'s Dijkstra, so an instance costs
one Dijkstra per node, and the same graph draws each leg of a route along the map.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance


@dataclass(frozen=True)
class Map:
    """A weighted graph with vertex positions, and the vertices an instance stands on.

    Parameters
    ----------
    xy
        Vertex positions, shape ``(R, 2)``.
    edges
        Directed arcs ``(E, 2)`` (a two-way road lists both directions).
    weights
        Arc lengths ``(E,)``, positive.
    nodes
        The vertex of each instance node, depots then tasks, shape ``(V,)`` (empty for a map
        with no instance on it yet).
    blocked
        For a grid: its occupancy, shape ``(H, W)``, row 0 at the top; drawn under routes.
    cell
        For a grid: the side of a cell in map units.
    """

    xy: np.ndarray
    edges: np.ndarray
    weights: np.ndarray
    nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    blocked: np.ndarray | None = None
    cell: float = 1.0

    @cached_property
    def graph(self) -> csr_matrix:
        """The arcs as a sparse ``(R, R)`` matrix, the shortest of parallel arcs kept (a
        sparse matrix would add them up)."""
        r = len(self.xy)
        key = self.edges[:, 0] * r + self.edges[:, 1]
        order = np.lexsort((self.weights, key))
        first = np.concatenate([[True], key[order][1:] != key[order][:-1]])
        keep = order[first]
        return csr_matrix((self.weights[keep], tuple(self.edges[keep].T)), shape=(r, r))

    @property
    def directed(self) -> bool:
        g = self.graph
        return (g != g.T).nnz > 0

    def costs(self) -> np.ndarray:
        """Shortest-path lengths between the instance's nodes, shape ``(V, V)``."""
        d = dijkstra(self.graph, directed=True, indices=self.nodes)[:, self.nodes]
        if not np.isfinite(d).all():
            i, j = np.argwhere(~np.isfinite(d))[0]
            raise HaloError(f"node {i} cannot reach node {j} on the map (it falls apart)")
        # both ways the same path on a two-way map, summed in another order: one value
        return d if self.directed else np.minimum(d, d.T)

    @cached_property
    def _predecessors(self) -> np.ndarray:
        _, pred = dijkstra(self.graph, directed=True, indices=self.nodes, return_predecessors=True)
        return pred

    def path(self, a: int, b: int) -> np.ndarray:
        """Positions along a shortest path from instance node ``a`` to node ``b``, ``(k, 2)``."""
        pred = self._predecessors[a]
        v, target = self.nodes[b], self.nodes[a]
        walk = [v]
        while v != target:
            v = pred[v]
            walk.append(v)
        return self.xy[walk[::-1]]


def grid_map(blocked: np.ndarray, cell: float = 1.0) -> Map:
    """The graph of a grid's free cells: 8 neighbours, diagonals only past two free cells
    (no cutting a shelf's corner), straight steps ``cell`` long and diagonal ones ``cell * 2**0.5``.

    Cell ``(i, j)`` (row ``i`` from the top) lies at ``((j + 0.5) cell, (H - i - 0.5) cell)``.
    """
    blocked = np.asarray(blocked, dtype=bool)
    if blocked.ndim != 2 or blocked.size == 0:
        raise HaloError(f"a grid map must be a 2-D array, got shape {blocked.shape}")
    if not cell > 0:
        raise HaloError(f"the cell size must be positive, got {cell}")
    if blocked.all():
        raise HaloError("the grid map has no free cell: every cell is an obstacle")
    h, w = blocked.shape
    free = ~blocked
    index = np.full((h, w), -1, np.int64)
    index[free] = np.arange(int(free.sum()))
    rows, cols = np.nonzero(free)
    xy = np.column_stack([(cols + 0.5) * cell, (h - rows - 0.5) * cell])
    edges, weights = [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        i2, j2 = rows + di, cols + dj
        ok = (i2 < h) & (j2 >= 0) & (j2 < w)
        ok[ok] &= free[i2[ok], j2[ok]]
        if di and dj:  # both cells the diagonal passes must be free
            ok[ok] &= free[rows[ok] + di, cols[ok]] & free[rows[ok], cols[ok] + dj]
        a, b = index[rows[ok], cols[ok]], index[i2[ok], j2[ok]]
        step = cell * (np.sqrt(2.0) if di and dj else 1.0)
        edges += [np.column_stack([a, b]), np.column_stack([b, a])]
        weights += [np.full(2 * len(a), step)]
    return Map(xy, np.concatenate(edges), np.concatenate(weights), blocked=blocked, cell=cell)


def read_grid(path: str | Path) -> np.ndarray:
    """An occupancy grid from a picture (``.png``: dark pixels are obstacles) or an ``.npy``
    array (non-zero cells are obstacles); shape ``(H, W)``, bool."""
    path = Path(path)
    if not path.is_file():
        raise HaloError(f"{path}: no such file")
    try:
        if path.suffix == ".npy":
            return np.load(path, allow_pickle=False) != 0
        if path.suffix == ".png":
            from matplotlib.image import imread

            pixels = imread(path)
            grey = pixels[..., :3].mean(axis=-1) if pixels.ndim == 3 else pixels
            return grey < 0.5
    except (OSError, ValueError, SyntaxError) as exc:
        raise HaloError(f"{path}: not a readable grid ({type(exc).__name__})") from None
    raise HaloError(f"{path}: a grid map is a .png or .npy file")


def warehouse(bays: int = 6, rows: int = 8, shelf: int = 10) -> np.ndarray:
    """A warehouse floor: ``rows`` x ``bays`` blocks of two shelves back to back, ``shelf``
    cells long, aisles two cells wide, cross aisles between blocks and a free border."""
    h = rows * 4 + 2 + 2
    w = bays * (shelf + 2) + 2
    blocked = np.zeros((h, w), bool)
    for r in range(rows):
        for b in range(bays):
            top, left = 2 + r * 4, 2 + b * (shelf + 2)
            blocked[top : top + 2, left : left + shelf] = True
    return blocked


def read_road(path: str | Path) -> Map:
    """A road graph from GraphML (as OSMnx writes it): vertices with ``x`` and ``y``, edges
    with ``length`` (else the straight distance); an undirected graph's edges go both ways."""
    import networkx as nx

    path = Path(path)
    if not path.is_file():
        raise HaloError(f"{path}: no such file")
    try:
        g = nx.read_graphml(path)
    except Exception as exc:  # networkx raises parser errors of several libraries
        raise HaloError(f"{path}: not a readable GraphML file ({type(exc).__name__})") from None
    names = list(g.nodes)
    if not names:
        raise HaloError(f"{path}: the road graph has no vertices")
    try:
        xy = np.array([[float(g.nodes[v]["x"]), float(g.nodes[v]["y"])] for v in names])
    except (KeyError, TypeError, ValueError):
        raise HaloError(f"{path}: every vertex needs numeric 'x' and 'y' attributes") from None
    at = {v: i for i, v in enumerate(names)}
    edges, weights = [], []
    for u, v, data in g.edges(data=True):
        a, b = at[u], at[v]
        length = float(data.get("length", np.hypot(*(xy[a] - xy[b]))))
        if not length > 0 or not np.isfinite(length):
            raise HaloError(f"{path}: edge {u} -> {v} has length {length}")
        pairs = [(a, b)] if g.is_directed() else [(a, b), (b, a)]
        edges += pairs
        weights += [length] * len(pairs)
    if not edges:
        raise HaloError(f"{path}: the road graph has no edges")
    return Map(xy, np.array(edges, np.int64), np.array(weights, float))


def map_instance(
    base: Map,
    num_tasks: int,
    num_robots: int,
    *,
    seed: int = 0,
    depot: tuple[float, float] | None = None,
    service: float = 0.0,
    name: str = "map",
) -> tuple[Instance, Map]:
    """An instance on a map: a depot and ``num_tasks`` tasks at distinct vertices, costs the
    shortest paths between them, and the map that draws its routes.

    Tasks are drawn uniformly among the vertices the depot can reach and return from; on a grid,
    among the free cells beside a shelf (where picking happens) when there are enough.

    Parameters
    ----------
    base
        The map (its ``nodes`` are ignored).
    depot
        The depot's position (the vertex nearest to it); default: the middle of the map's
        lowest edge.
    service
        Service time of every task.
    """
    rng = np.random.default_rng(seed)
    if depot is None:  # a dock at the front: the middle of the map's lowest edge
        lo, hi = base.xy.min(axis=0), base.xy.max(axis=0)
        depot = (0.5 * (lo[0] + hi[0]), lo[1])
    home = int(np.argmin(np.linalg.norm(base.xy - np.asarray(depot, float), axis=1)))
    _, part = connected_components(base.graph, directed=True, connection="strong")
    candidates = np.flatnonzero(part == part[home])
    candidates = candidates[candidates != home]
    if base.blocked is not None:
        beside = candidates[_beside_shelf(base)[candidates]]
        if len(beside) >= num_tasks:
            candidates = beside
    if num_tasks > len(candidates):
        raise HaloError(f"the map has {len(candidates)} places for tasks, not {num_tasks}")
    tasks = np.sort(rng.choice(candidates, num_tasks, replace=False))
    on_map = Map(
        base.xy, base.edges, base.weights, np.concatenate([[home], tasks]), base.blocked, base.cell
    )
    instance = Instance(
        base.xy[tasks],
        base.xy[[home]],
        num_robots,
        name=name,
        task_ids=np.arange(1, num_tasks + 1),
        depot_ids=np.zeros(1, np.int64),
        costs=on_map.costs(),
        service=np.full(num_tasks, float(service)) if service else None,
    )
    return instance, on_map


def _beside_shelf(grid: Map) -> np.ndarray:
    """Per vertex of a grid map: whether a 4-neighbour cell is blocked, shape ``(R,)``."""
    b = np.pad(grid.blocked, 1, constant_values=False)
    near = b[:-2, 1:-1] | b[2:, 1:-1] | b[1:-1, :-2] | b[1:-1, 2:]
    return near[~grid.blocked]
