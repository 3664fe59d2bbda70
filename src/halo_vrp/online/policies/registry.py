"""The online policies by name: the one list the command line, the bench and the docs read.

Each entry holds a factory and a one-line summary. The factories import their policy when
called, so reading the names (the command line's choices) loads neither torch nor OR-Tools.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from halo_vrp.errors import HaloError
from halo_vrp.online.contract import Policy


@dataclass(frozen=True)
class PolicyEntry:
    """One registered name.

    Attributes
    ----------
    name
        What the command line and the bench call it.
    summary
        One line for help texts and the docs.
    make
        Builds the policy with its shipped settings; ``None`` for a reference that is not a
        policy (the offline oracle, ``halo_vrp.online.oracle.oracle_result``).
    in_default_bench
        Whether ``halo bench online`` runs it unless told otherwise (slow ones are opt-in).
    """

    name: str
    summary: str
    make: Callable[[], Policy] | None
    in_default_bench: bool = True


def _roster(**kw) -> Callable[[], Policy]:
    def make() -> Policy:
        from halo_vrp.online.policies.roster import Roster

        return Roster(**kw)

    return make


def _halo_local() -> Policy:
    from halo_vrp.online.policies.halo_local import HaloLocal

    return HaloLocal()


def _own_route() -> Policy:
    from halo_vrp.online.policies.own_route import OwnRoute

    return OwnRoute()


def _greedy() -> Policy:
    from halo_vrp.online.policies.greedy import Greedy

    return Greedy()


def _cbba() -> Policy:
    from halo_vrp.online.policies.cbba import CBBA

    return CBBA()


def _ortools_rh() -> Policy:
    from halo_vrp.online.policies.central import OrtoolsRH

    return OrtoolsRH()


def _polish_rh() -> Policy:
    from halo_vrp.online.policies.central import PolishRH

    return PolishRH()


# in the bench's column order
ENTRIES = (
    PolicyEntry(
        "halo",
        "roster with the roster prior built by the network",
        _roster(prior="halo"),
    ),
    PolicyEntry(
        "roster",
        "the default: the sweep-built roster prior, joint plans among robots that know alike",
        _roster(),
    ),
    PolicyEntry(
        "halo-local",
        "the network on each robot's local subgraph, with silent nodes",
        _halo_local,
    ),  # fmt: skip
    PolicyEntry("own-route", "every robot routes every outstanding task it knows", _own_route),
    PolicyEntry("greedy", "every robot chains the nearest known outstanding tasks", _greedy),
    PolicyEntry("cbba", "a bundle auction among radio neighbours, min-max bids", _cbba),
    PolicyEntry(
        "ortools-rh", "central: OR-Tools min-max re-solved at every completion", _ortools_rh
    ),
    PolicyEntry(
        "polish-rh",
        "central: min-max polish re-run at every completion",
        _polish_rh,
        in_default_bench=False,  # slow at large fleets: run when named
    ),
    PolicyEntry("oracle", "reference: every task known at the start, solved offline", None),
)
REGISTRY: dict[str, PolicyEntry] = {e.name: e for e in ENTRIES}
DEFAULT_POLICY = "roster"  # what halo simulate and halo mission run unless told otherwise
# every name the command line and the bench accept, the oracle included, in column order
NAMES: tuple[str, ...] = tuple(REGISTRY)
BENCH_DEFAULT: tuple[str, ...] = tuple(e.name for e in ENTRIES if e.in_default_bench)


def get_policy(name: str) -> Policy:
    """A new policy registered as ``name``, with its shipped settings.

    Raises ``HaloError`` for an unknown name and for ``"oracle"``, a
    reference rather than a policy (``halo_vrp.online.oracle.oracle_result``).
    """
    entry = REGISTRY.get(name)
    if entry is None:
        raise HaloError(f"unknown online policy {name!r}; choose one of {', '.join(NAMES)}")
    if entry.make is None:
        raise HaloError(f"{name!r} is a reference, not a policy: see oracle_result")
    return entry.make()


def describe() -> str:
    """Every name with its summary, ``"name: summary; ..."`` (help texts, the docs' table)."""
    return "; ".join(f"{e.name}: {e.summary}" for e in ENTRIES)
