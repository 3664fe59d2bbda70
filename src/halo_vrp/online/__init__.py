"""The online, decentralised setting: a partially observable multi-depot simulator and policies.

The names below load on first use, so reading the policy registry (the command line's
choices) imports neither torch, OR-Tools nor the simulator.
"""

from importlib import import_module

# name -> the module that holds it
_EXPORTS = {
    "CBBA": "halo_vrp.online.policies.cbba",
    "auction": "halo_vrp.online.policies.cbba",
    "OrtoolsRH": "halo_vrp.online.policies.central",
    "PolishRH": "halo_vrp.online.policies.central",
    "SimConfig": "halo_vrp.online.config",
    "Policy": "halo_vrp.online.contract",
    "RobotView": "halo_vrp.online.contract",
    "StandingOrders": "halo_vrp.online.contract",
    "Greedy": "halo_vrp.online.policies.greedy",
    "Knowledge": "halo_vrp.online.robot.knowledge",
    "HaloLocal": "halo_vrp.online.policies.halo_local",
    "Roster": "halo_vrp.online.policies.roster",
    "oracle_result": "halo_vrp.online.oracle",
    "OwnRoute": "halo_vrp.online.policies.own_route",
    "NAMES": "halo_vrp.online.policies.registry",
    "PolicyEntry": "halo_vrp.online.policies.registry",
    "REGISTRY": "halo_vrp.online.policies.registry",
    "get_policy": "halo_vrp.online.policies.registry",
    "Robots": "halo_vrp.online.robot.robots",
    "SimResult": "halo_vrp.online.result",
    "Trace": "halo_vrp.online.result",
    "Scenario": "halo_vrp.online.world.scenario",
    "simulate": "halo_vrp.online.simulator",
    "World": "halo_vrp.online.world.truth",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(_EXPORTS[name]), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
