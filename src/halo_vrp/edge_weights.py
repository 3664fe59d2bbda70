"""TSPLIB edge weights: the weight types' cost functions, the explicit matrix layouts, and an
embedding of a matrix into the plane.

``vrplib`` reads the sections of a file but computes only the ``*_2D`` weight types (with a
Gram-matrix formula whose rounding error can move ``CEIL_2D`` of an integer distance up by one)
and unpacks only two of TSPLIB's nine matrix layouts. The definitions here are TSPLIB's own
(Reinelt, "TSPLIB 95", section 2), written out because no maintained library computes them.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.errors import HaloError


def cdist(a: np.ndarray, b: np.ndarray, metric: str = "euclidean") -> np.ndarray:
    """``scipy.spatial.distance.cdist``, imported when first needed (scipy loads slowly, and a
    float ``EUC_2D`` file needs no matrix)."""
    from scipy.spatial.distance import cdist as scipy_cdist

    return scipy_cdist(a, b, metric)


def _nint(x: np.ndarray) -> np.ndarray:
    """TSPLIB's ``nint``: ``(int) (x + 0.5)``, for the non-negative values it is used on."""
    return np.floor(x + 0.5)


def _euclid(xy: np.ndarray) -> np.ndarray:
    return cdist(xy, xy)


def _att(xy: np.ndarray) -> np.ndarray:
    r = np.sqrt(cdist(xy, xy, "sqeuclidean") / 10.0)
    t = _nint(r)
    return np.where(t < r, t + 1, t)


def _geo(xy: np.ndarray) -> np.ndarray:
    """Great-circle distances in km of ``DDD.MM`` latitude (x) and longitude (y).

    Degrees are truncated as in TSPLIB's reference code (``(int) x``), as Concorde and LKH do.
    """
    deg = np.trunc(xy)
    rad = 3.141592 * (deg + 5.0 * (xy - deg) / 3.0) / 180.0  # TSPLIB's PI, on purpose
    lat, lon = rad[:, 0], rad[:, 1]
    q1 = np.cos(lon[:, None] - lon[None])
    q2 = np.cos(lat[:, None] - lat[None])
    q3 = np.cos(lat[:, None] + lat[None])
    arc = np.arccos(np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0))
    d = np.trunc(6378.388 * arc + 1.0)
    np.fill_diagonal(d, 0.0)
    return d


# EDGE_WEIGHT_TYPE -> costs of 2-D coordinates, shape (n, 2) -> (n, n). EUC_2D is float by
# default (mTSPLib and the min-max literature use float distances); see coordinate_costs.
COORDINATE_TYPES = {
    "EUC_2D": lambda xy: _nint(_euclid(xy)),
    "CEIL_2D": lambda xy: np.ceil(_euclid(xy)),
    "FLOOR_2D": lambda xy: np.floor(_euclid(xy)),  # vrplib's extension
    "EXACT_2D": lambda xy: np.round(_euclid(xy) * 1000),  # vrplib's extension
    "MAN_2D": lambda xy: _nint(cdist(xy, xy, "cityblock")),
    "MAX_2D": lambda xy: np.maximum(
        _nint(np.abs(xy[:, None, 0] - xy[None, :, 0])),
        _nint(np.abs(xy[:, None, 1] - xy[None, :, 1])),
    ),
    "ATT": _att,
    "GEO": _geo,
}
REFUSED_TYPES = {
    "EUC_3D": "3-D coordinates",
    "MAX_3D": "3-D coordinates",
    "MAN_3D": "3-D coordinates",
    "XRAY1": "crystallography costs",
    "XRAY2": "crystallography costs",
    "SPECIAL": "a user-defined cost function",
}


def coordinate_costs(kind: str, xy: np.ndarray, tsplib_rounding: bool = False) -> np.ndarray | None:
    """The cost matrix an ``EDGE_WEIGHT_TYPE`` gives coordinates ``xy`` (n, 2), or ``None``
    for float Euclidean distances (``EUC_2D`` without ``tsplib_rounding``)."""
    if kind == "EUC_2D" and not tsplib_rounding:
        return None
    if kind in REFUSED_TYPES:
        raise HaloError(f"EDGE_WEIGHT_TYPE {kind} ({REFUSED_TYPES[kind]}) is not supported")
    if kind not in COORDINATE_TYPES:
        known = ", ".join([*COORDINATE_TYPES, "EXPLICIT"])
        raise HaloError(f"unknown EDGE_WEIGHT_TYPE {kind!r} (supported: {known})")
    return COORDINATE_TYPES[kind](xy)


def _triangle(values: np.ndarray, n: int, upper: bool, diagonal: bool) -> np.ndarray:
    """A symmetric matrix from one triangle read row by row."""
    k = 0 if diagonal else 1
    rows, cols = np.triu_indices(n, k) if upper else np.tril_indices(n, -k)
    out = np.zeros((n, n))
    out[rows, cols] = values
    out[cols, rows] = values
    return out


# EDGE_WEIGHT_FORMAT -> (upper, diagonal) of the triangle read row by row. A triangle read
# column by column is the other triangle read row by row, so the *_COL layouts map onto rows.
TRIANGLES = {
    "UPPER_ROW": (True, False),
    "LOWER_ROW": (False, False),
    "UPPER_DIAG_ROW": (True, True),
    "LOWER_DIAG_ROW": (False, True),
    "UPPER_COL": (False, False),
    "LOWER_COL": (True, False),
    "UPPER_DIAG_COL": (False, True),
    "LOWER_DIAG_COL": (True, True),
}


def unpack_matrix(fmt: str | None, values: np.ndarray, n: int) -> np.ndarray:
    """The ``(n, n)`` matrix of an ``EDGE_WEIGHT_SECTION`` read as one stream of ``values``."""
    if fmt == "FULL_MATRIX":
        need = n * n
    elif fmt in TRIANGLES:
        need = n * (n + 1) // 2 if TRIANGLES[fmt][1] else n * (n - 1) // 2
    else:
        known = ", ".join(["FULL_MATRIX", *TRIANGLES])
        raise HaloError(f"unknown EDGE_WEIGHT_FORMAT {fmt!r} (supported: {known})")
    if len(values) != need:
        raise HaloError(
            f"EDGE_WEIGHT_SECTION holds {len(values)} values; {fmt} of {n} nodes needs {need}"
        )
    if fmt == "FULL_MATRIX":
        return values.reshape(n, n)
    return _triangle(values, n, *TRIANGLES[fmt])


def embed(costs: np.ndarray) -> np.ndarray:
    """Positions (n, 2) whose distances approximate ``costs`` (n, n): classical MDS.

    Classical (Torgerson) MDS is the top two eigenvectors of the double-centred squared
    costs; it is exact when the costs are Euclidean and a fair picture otherwise. An
    asymmetric matrix is embedded by its symmetric part.
    """
    from scipy.linalg import eigh

    n = len(costs)
    if n < 3:
        return np.column_stack([costs[0] if n else np.zeros(0), np.zeros(n)])
    sym = 0.5 * (costs + costs.T)
    sq = sym**2
    centred = sq - sq.mean(axis=0) - sq.mean(axis=1)[:, None] + sq.mean()
    vals, vecs = eigh(-0.5 * centred, subset_by_index=[n - 2, n - 1])
    return vecs[:, ::-1] * np.sqrt(np.maximum(vals[::-1], 0.0))
