"""halo-vrp: min-max multi-robot routing, offline and online, with the HALO allocator.

``read`` loads on first use (the readers take a while to import; ``solve`` cannot wait: it is also
the name of its module), and the learned parts (``halo_vrp.allocator.model``,
``halo_vrp.allocator.policy``, ``halo_vrp.train``) import torch and are left out of this namespace,
so that the classical path starts quickly.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

from halo_vrp.errors import HaloError
from halo_vrp.generate import generate
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution
from halo_vrp.solve import solve

_LAZY = {"read": "halo_vrp.io"}
__all__ = ["HaloError", "Instance", "Solution", "generate", "read", "solve"]
try:
    __version__ = version("halo-vrp")  # written once, in pyproject.toml
except PackageNotFoundError:  # a source tree on the path, not installed
    __version__ = "0+unknown"


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(_LAZY[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
