"""Single-robot routing: one batch interface, several routers, and a name registry."""

from __future__ import annotations

from halo_vrp.errors import HaloError
from halo_vrp.routing.base import Router, route_allocation, route_shares
from halo_vrp.routing.exact import ExactRouter, LKHRouter
from halo_vrp.routing.numba_router import NumbaRouter
from halo_vrp.routing.ortools_router import ORToolsRouter

ROUTERS = {
    "numba": NumbaRouter,
    "ortools": ORToolsRouter,
    "exact": ExactRouter,
    "lkh": LKHRouter,
}


def get_router(name: str = "numba") -> Router:
    """The router registered as ``name``, with its default parameters.

    Names: ``"numba"`` (default), ``"ortools"``, ``"exact"`` (at most 12 tasks per problem),
    ``"lkh"`` (needs the optional ``elkai`` package). Raises ``HaloError`` for an unknown
    name, listing the known ones.
    """
    try:
        return ROUTERS[name]()
    except KeyError:
        raise HaloError(
            f"unknown router {name!r}; choose one of {', '.join(sorted(ROUTERS))}"
        ) from None


__all__ = [
    "ExactRouter",
    "LKHRouter",
    "NumbaRouter",
    "ORToolsRouter",
    "Router",
    "get_router",
    "route_allocation",
    "route_shares",
]
