"""A mission file: what every process of a mission reads before it starts."""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.online.config import SimConfig

FORMAT = 1


@dataclass(frozen=True)
class Mission:
    """One mission as its processes share it.

    Attributes
    ----------
    name
        The key expressions' prefix (``halo/<name>/...``): letters, digits, ``-`` and ``_``.
    policy
        A registered policy name (``halo_vrp.online.policies.registry``).
    config
        The mission's parameters; the world draws its scenario from them.
    fleet_depots
        Shape ``(M, 2)``: every robot's depot, published before the mission.
    """

    name: str
    policy: str
    config: SimConfig
    fleet_depots: np.ndarray

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_-]+", self.name):
            raise HaloError(f"mission name {self.name!r}: letters, digits, - and _ only")
        if np.shape(self.fleet_depots) != (self.config.num_robots, 2):
            raise HaloError(
                f"fleet depots of shape {np.shape(self.fleet_depots)} for "
                f"{self.config.num_robots} robots"
            )

    @classmethod
    def new(cls, config: SimConfig, policy: str, name: str = "mission") -> Mission:
        """The mission of ``config`` (its fleet's depots from the scenario's draws)."""
        # the world's module: a robot process reads mission files, it never draws scenarios
        from halo_vrp.online.world.scenario import Scenario

        return cls(name, policy, config, Scenario.sample(config).depots)

    def write(self, path: str | Path) -> None:
        doc = {
            "format": FORMAT,
            "name": self.name,
            "policy": self.policy,
            "config": asdict(self.config),
            "fleet_depots": self.fleet_depots.tolist(),
        }
        Path(path).write_text(json.dumps(doc, indent=1) + "\n")

    @classmethod
    def read(cls, path: str | Path) -> Mission:
        """The mission in ``path``; one ``HaloError`` line for anything wrong with it."""
        try:
            doc = json.loads(Path(path).read_text())
            if doc.get("format") != FORMAT:
                raise HaloError(f"format {doc.get('format')!r}, expected {FORMAT}")
            name, policy = str(doc["name"]), str(doc["policy"])
            config = SimConfig(**doc["config"])
            fleet_depots = np.asarray(doc["fleet_depots"], dtype=np.float64)
            return cls(name, policy, config, fleet_depots)
        except OSError as err:
            raise HaloError(f"cannot read the mission file {path}: {err.strerror}") from None
        except (ValueError, KeyError, TypeError, HaloError) as err:
            raise HaloError(f"mission file {path}: {err}") from None
