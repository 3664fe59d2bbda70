"""The robot side: what each robot knows and decides, from its observations and messages."""

from halo_vrp.online.robot.knowledge import Knowledge
from halo_vrp.online.robot.robots import Robots

__all__ = ["Knowledge", "Robots"]
