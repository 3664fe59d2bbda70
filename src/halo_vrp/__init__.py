"""halo-vrp: min-max multi-robot routing, offline and online, with the HALO allocator.

The learned parts (``halo_vrp.model``, ``halo_vrp.policy``, ``halo_vrp.train``) import torch
and are left out of this namespace so that the classical path starts quickly.
"""

from halo_vrp.errors import HaloError
from halo_vrp.generate import generate
from halo_vrp.instance import Instance
from halo_vrp.io import read
from halo_vrp.solution import Solution
from halo_vrp.solve import solve

__all__ = ["HaloError", "Instance", "Solution", "generate", "read", "solve"]
__version__ = "0.2.0"  # the one place the version is written (pyproject reads it)
