"""The truth side of the online simulator: the mission, its random draws, physics and radio."""

from halo_vrp.online.world.scenario import Scenario
from halo_vrp.online.world.truth import World

__all__ = ["Scenario", "World"]
