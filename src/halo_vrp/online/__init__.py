"""The online, decentralised setting: a partially observable multi-depot simulator and policies."""

from halo_vrp.online.cbba import CBBA, auction
from halo_vrp.online.central import OrtoolsRH
from halo_vrp.online.config import SimConfig
from halo_vrp.online.halo import HaloOnline
from halo_vrp.online.oracle import oracle_result
from halo_vrp.online.policies import Greedy, OwnRoute, Policy, RobotView, get_policy
from halo_vrp.online.result import SimResult, Trace
from halo_vrp.online.simulate import simulate
from halo_vrp.online.world import Scenario, World

__all__ = [
    "CBBA",
    "Greedy",
    "HaloOnline",
    "OrtoolsRH",
    "OwnRoute",
    "Policy",
    "RobotView",
    "Scenario",
    "SimConfig",
    "SimResult",
    "Trace",
    "World",
    "auction",
    "get_policy",
    "oracle_result",
    "simulate",
]
