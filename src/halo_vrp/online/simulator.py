"""One online run: both mission endings of the same scenario."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.online.config import SimConfig
from halo_vrp.online.contract import Policy
from halo_vrp.online.policies.registry import get_policy
from halo_vrp.online.result import Outcome, SimResult, Trace
from halo_vrp.online.world import World
from halo_vrp.online.world.scenario import Scenario
from halo_vrp.threads import pools


def simulate(
    config: SimConfig,
    policy: Policy | str,
    *,
    trace: bool = False,
    threads: int = 1,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run the mission of ``config`` under ``policy`` with and without the beacon.

    The two endings (see ``halo_vrp.online.world``) are two worlds over the same scenario
    (depots, tasks, crashes, message-loss stream); they agree until their endings part (a robot
    goes home by the local rule, or waits at a rally point where the beacon world's robot waits
    at its depot), so for a ``stateless`` policy without a
    trace that shared prefix is simulated once (``_run_forked``). ``makespan`` and
    ``completion_time`` come from the beacon world, ``makespan_local`` and
    ``completion_time_local`` from the other; every other measure, and the trace, from the world
    ``config.beacon`` names.

    Parameters
    ----------
    config
        The mission.
    policy
        A ``Policy`` or a registered name
        (``halo_vrp.online.policies.registry``).
    trace
        Keep waypoints and completions (see ``Trace``).
    threads
        numba and torch threads (``halo_vrp.threads.pools``): one by default, as every
        replan is small (``halo_vrp.threads``). The outcome does not depend on it.
    progress
        Called with the simulated time after every step of either world (a progress bar).
    """
    if isinstance(policy, str):
        policy = get_policy(policy)
    if threads < 1:
        raise HaloError(f"threads must be at least 1, got {threads}")
    with pools(threads):
        policy.warm_up()
        scenario = Scenario.sample(config)
        if trace or not policy.stateless:
            outcomes = []
            for beacon in (True, False):  # one after the other: one world in memory at a time
                world = World(
                    config, policy, beacon=beacon, trace=trace and config.beacon == beacon,
                    scenario=scenario,
                )  # fmt: skip
                world.on_step = progress
                outcomes.append(world.run())
            with_beacon, local = outcomes
        else:
            with_beacon, local = _run_forked(config, policy, scenario, progress)
    return combine(config, scenario, with_beacon, local, trace)


def combine(
    config: SimConfig, scenario: Scenario, with_beacon: Outcome, local: Outcome, trace: bool
) -> SimResult:
    """One run's result from its two worlds' outcomes (``simulate``'s docstring says which
    measure comes from which)."""
    main = with_beacon if config.beacon else local
    ms = np.asarray(main.replan_ms)
    return SimResult(
        makespan=with_beacon.end_time,
        makespan_local=local.end_time,
        completion_time=with_beacon.completion_time,
        completion_time_local=local.completion_time,
        tasks_total=config.num_tasks,
        tasks_completed=main.tasks_completed,
        complete=with_beacon.status == "ok" and local.status == "ok",
        status=with_beacon.status,
        status_local=local.status,
        replan_ms_mean=float(ms.mean()) if len(ms) else 0.0,
        replan_ms_p95=float(np.percentile(ms, 95)) if len(ms) else 0.0,
        replans=len(ms),
        messages=main.messages,
        messages_delivered=main.messages_delivered,
        duplicate_arrivals=main.duplicate_arrivals,
        targets_taken_by_others=main.targets_taken_by_others,
        distance=main.distance,
        trace=Trace(scenario.tasks, scenario.depots, main.waypoints, main.completions, main.frames)
        if trace
        else None,
    )


def _run_forked(
    config: SimConfig, policy: Policy, scenario: Scenario, progress=None
) -> tuple[Outcome, Outcome]:
    """The beacon world's and the local-rule world's outcomes, the shared prefix run once.

    The two worlds make the same moves until their endings part (``Robots.endings_parted``: a
    robot goes home by the local rule, or waits at a rally point) or the last task is done (the
    beacon ends the mission): the ending only matters there. So one world runs with the local
    rule, keeping a fork of itself from the start of each step; at the first step where the
    endings part, the beacon world goes on from that step's fork, and the local world from
    where it is. Same outcomes as two separate runs, bit for bit, for about the cost of the
    longer one alone when the endings part late.
    """
    local = World(config, policy, beacon=False, scenario=scenario)
    local.on_step = progress
    while True:
        before = local.fork()
        local.begin_step()
        outcome = local.end_step()  # the endings may part in either half of the step
        parted = local.robots.endings_parted
        if parted or local.completed == config.num_tasks or outcome is not None:
            break
        if progress is not None:
            progress(local.t)
    before.beacon = before.robots.beacon = True
    with_beacon = before.run()
    return with_beacon, outcome if outcome is not None else local.run()
