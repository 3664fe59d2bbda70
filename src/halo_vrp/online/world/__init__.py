"""The truth side of the online simulator: the mission, its random draws, physics and radio."""

from halo_vrp.online.world.mission import World
from halo_vrp.online.world.scenario import Scenario

__all__ = ["Scenario", "World"]
