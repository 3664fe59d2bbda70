"""The world process: the truth of a mission, its robots in other processes, over Zenoh."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from halo_vrp.errors import HaloError
from halo_vrp.online.policies.registry import get_policy
from halo_vrp.online.result import SimResult
from halo_vrp.online.runtime import DEADLINE_S, JOIN_S
from halo_vrp.online.runtime.mission import Mission
from halo_vrp.online.runtime.schema import MessageError, decode, encode, end_key
from halo_vrp.online.runtime.stand_in import Link, RemoteRobots
from halo_vrp.online.runtime.transport import Inbox, open_session
from halo_vrp.online.simulator import combine
from halo_vrp.online.world.scenario import Scenario
from halo_vrp.online.world.truth import World

log = logging.getLogger("halo.world")


def wait_for_robots(hellos: Inbox, mission: Mission, timeout: float) -> None:
    """Until every robot of the mission said hello (``HaloError`` after ``timeout`` s)."""
    waiting, end = set(range(mission.config.num_robots)), time.monotonic() + timeout
    while waiting:
        sample = hellos.get(max(0.0, end - time.monotonic()))
        if sample is None:
            raise HaloError(f"robots {sorted(waiting)} did not join within {timeout:g} s")
        try:
            waiting.discard(int(decode(sample[1], "hello")["robot"]))
        except MessageError as err:
            log.warning("dropped a message on %s: %s", sample[0], err)


def run_world(
    mission: Mission,
    session,
    *,
    trace: bool = False,
    deadline: float = DEADLINE_S,
    hz: float | None = None,
) -> tuple[SimResult, list[float]]:
    """Run both endings of ``mission`` with its robots in other processes, lock-step or at
    ``hz`` steps a second (``halo_vrp.online.runtime.stand_in``). Lock-step gives the result of
    ``simulate(mission.config, mission.policy)`` while every robot answers within ``deadline``
    seconds a phase. Also returns every answer's latency (inbox sent to answer taken), ms."""
    cfg = mission.config
    policy = get_policy(mission.policy)
    if policy.central:
        raise HaloError(f"{mission.policy!r} plans for the whole fleet: it does not run on robots")
    scenario = Scenario.sample(cfg)
    link = Link(session, mission.name, cfg.num_robots)
    wait_for_robots(link.hellos, mission, timeout=max(deadline, JOIN_S))
    outcomes, latency = [], []
    for world, beacon in enumerate((True, False)):
        traced = trace and cfg.beacon == beacon
        robots = RemoteRobots(link, world, cfg, trace=traced, deadline=deadline, hz=hz)
        sim = World(cfg, policy, beacon=beacon, trace=traced, scenario=scenario, robots=robots)
        outcomes.append(sim.run())
        latency += robots.latency_ms
    session.put(end_key(mission.name), encode("end", world=1))
    return combine(cfg, scenario, *outcomes, trace), latency


def world_command(
    mission_path: str,
    endpoint: str,
    json_path: str,
    trace_path: str | None,
    deadline: float,
    hz: float | None,
) -> list[float]:
    """``halo world``: serve the mission's truth and write its result (and trace); returns the
    answers' latencies (``run_world``)."""
    logging.basicConfig(format="halo world: %(message)s")
    mission = Mission.read(mission_path)
    session = open_session(endpoint)
    try:
        traced = trace_path is not None
        result, latency = run_world(mission, session, trace=traced, deadline=deadline, hz=hz)
    finally:
        session.close()
    Path(json_path).write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    if trace_path:
        result.write_trace(trace_path)
    return latency
