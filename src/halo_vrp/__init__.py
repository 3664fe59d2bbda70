"""halo-vrp: min-max multi-robot routing, offline and online, with the HALO allocator."""

from halo_vrp.errors import HaloError
from halo_vrp.generate import generate
from halo_vrp.instance import Instance
from halo_vrp.solution import Solution

__all__ = ["HaloError", "Instance", "Solution", "generate"]
__version__ = "0.1.0"
