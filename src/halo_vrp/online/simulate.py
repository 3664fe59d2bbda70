"""One online run: both mission endings of the same scenario."""

from __future__ import annotations

import numpy as np

from halo_vrp.online.config import SimConfig
from halo_vrp.online.policies import Policy, get_policy
from halo_vrp.online.result import SimResult, Trace
from halo_vrp.online.world import Scenario, World


def simulate(config: SimConfig, policy: Policy | str, *, trace: bool = False) -> SimResult:
    """Run the mission of ``config`` under ``policy`` with and without the beacon.

    The two endings (see :mod:`halo_vrp.online.world`) are two worlds over the same scenario
    (depots, tasks, crashes, message-loss stream); they agree until a robot first goes home by
    the local rule. ``makespan`` and ``completion_time`` come from the beacon world,
    ``makespan_local`` and ``completion_time_local`` from the other; every other measure, and the
    trace, from the world ``config.beacon`` names.

    Parameters
    ----------
    config
        The mission.
    policy
        A :class:`~halo_vrp.online.policies.Policy` or a registered name.
    trace
        Keep waypoints and completions (see :class:`~halo_vrp.online.result.Trace`).
    """
    if isinstance(policy, str):
        policy = get_policy(policy)
    warm_up = getattr(policy, "warm_up", None)
    if warm_up is not None:
        warm_up()
    scenario = Scenario.sample(config)
    with_beacon = World(
        config, policy, beacon=True, trace=trace and config.beacon, scenario=scenario
    ).run()
    local = World(
        config, policy, beacon=False, trace=trace and not config.beacon, scenario=scenario
    ).run()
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
