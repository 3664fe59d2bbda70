"""What the ``vrplib`` parser leaves out of a VRPLIB/TSPLIB text, read here beside it.

vrplib unpacks only two of TSPLIB's matrix layouts, and it drops the node id that opens each
row of a node section, keeping the rows in file order, which TSPLIB does not require to be the
ids' order. Sections end by vrplib's own rule: the next ``*_SECTION`` line or ``EOF``.
"""

from __future__ import annotations

import numpy as np

from halo_vrp.errors import HaloError


def section_end(lines: list[str], start: int) -> int:
    """The line after the section whose header is ``lines[start]``, by vrplib's own rule: the
    next ``*_SECTION`` line or ``EOF``."""
    return next(
        (i for i in range(start + 1, len(lines)) if "_SECTION" in lines[i] or "EOF" in lines[i]),
        len(lines),
    )


def split_edge_weights(text: str) -> tuple[str, np.ndarray | None]:
    """The file without its ``EDGE_WEIGHT_SECTION``, and that section's values in order.

    vrplib unpacks only two of TSPLIB's matrix layouts and fails on the others, so the section
    is taken out before vrplib reads the rest and unpacked by
    ``halo_vrp.edge_weights.unpack_matrix``.
    """
    lines = text.splitlines()
    heads = [i for i, line in enumerate(lines) if "EDGE_WEIGHT_SECTION" in line]
    if not heads:
        return text, None
    start = heads[0]
    stop = section_end(lines, start)
    body = " ".join(line for line in lines[start + 1 : stop] if not line.strip().startswith("#"))
    try:
        values = np.array(body.split(), dtype=np.float64)
    except ValueError:
        raise HaloError("EDGE_WEIGHT_SECTION holds a non-numeric value") from None
    return "\n".join(lines[:start] + lines[stop:]), values


# Sections with one row per node, each row opening with the node's id.
_NODE_SECTIONS = ("node_coord", "display_data", "service_time", "demand")


def node_ids(text: str) -> dict[str, list[str]]:
    """Each node section's first column (the node ids as written), in the file's row order.

    vrplib drops that column and keeps the rows in file order, which TSPLIB does not require
    to be the ids' order, so the ids are read here, beside it.
    """
    lines = [line.strip() for line in text.splitlines()]
    lines = [line for line in lines if line and not line.startswith("#")]  # vrplib's text2lines
    ids = {}
    for start, head in enumerate(lines):
        name = head.strip(" :").removesuffix("_SECTION").lower()
        if "_SECTION" in head and name in _NODE_SECTIONS:
            ids[name] = [line.split()[0] for line in lines[start + 1 : section_end(lines, start)]]
    return ids


def id_order(ids: list[str], label: str) -> np.ndarray:
    """The rows of a node section in id order, for ids that number the nodes ``1..n`` once
    each (``n`` the section's rows, already checked against ``DIMENSION``)."""
    try:
        nodes = np.array([int(tok) for tok in ids], dtype=np.int64)
    except ValueError:
        bad = next(tok for tok in ids if not tok.lstrip("+-").isdigit())
        raise HaloError(f"{label} has a node id that is not an integer ({bad!r})") from None
    n = len(nodes)
    outside = (nodes < 1) | (nodes > n)
    if outside.any():
        raise HaloError(f"{label} lists node {nodes[outside][0]}, outside 1..{n}")
    seen = np.bincount(nodes, minlength=n + 1)
    if (seen > 1).any():
        raise HaloError(f"{label} lists node {int(np.argmax(seen > 1))} twice")
    return np.argsort(nodes)
