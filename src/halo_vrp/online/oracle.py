"""The offline oracle: every task known at ``t = 0``, solved once by the best offline method.

A reference for the online policies, not a policy: the oracle knows all ``N`` tasks of the
scenario at the start, hidden ones included (hidden tasks only exist in the online world), and
plans once, with every robot at its depot. It ignores crashes and message loss (there are no
messages). Its makespan is therefore a lower-bound-like reference: what a perfectly informed
central planner achieves with the project's best offline solver, not a proven bound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.online.config import SimConfig
from halo_vrp.online.result import SimResult, Trace
from halo_vrp.online.world.scenario import Scenario
from halo_vrp.solution import Solution


@dataclass(frozen=True)
class OracleResult(SimResult):
    """A ``SimResult`` with the offline method that made it (e.g. ``"sweep+polish"``)."""

    method: str = ""


def oracle_instance(config: SimConfig, scenario: Scenario | None = None) -> Instance:
    """The offline instance of ``config``'s scenario: all tasks, robot ``i`` at depot ``i``.

    The depots array has one row per robot, so ``Instance``'s rule "robot ``i`` belongs to depot
    ``i mod K``" puts robot ``i`` exactly at ``scenario.depots[i]``, where it starts and ends.
    """
    sc = scenario or Scenario.sample(config)
    return Instance(sc.tasks, sc.depots, config.num_robots, name=f"oracle-{config.seed}")


def oracle_solve(
    config: SimConfig,
    method: str = "best",
    polish_s: float = 1.0,
    scenario: Scenario | None = None,
) -> tuple[Solution, str, float]:
    """Solve the oracle instance offline: the solution, what made it, and the total solve time
    in seconds.

    ``method="best"`` runs ``sweep`` + polish and ``halo`` (greedy and 8 samples, the best) +
    polish through ``halo_vrp.solve.solve`` and keeps the smaller makespan (sweep on a
    tie). Any other name is one method of ``halo_vrp.methods.METHODS`` (``halo`` then uses 8
    samples too). Solve times exclude model loading and numba's one-off compilation, as
    ``halo_vrp.solve.solve`` reports them.
    """
    from halo_vrp.baselines.polish import polish
    from halo_vrp.budget import Budget
    from halo_vrp.methods import METHODS
    from halo_vrp.solve import solve, warm_up

    if method != "best" and method not in METHODS:
        choices = ", ".join(["best", *METHODS])
        raise HaloError(f"unknown oracle method {method!r}; choose from {choices}")
    inst = oracle_instance(config, scenario)
    names = ["sweep", "halo"] if method == "best" else [method]
    best, total = None, 0.0
    for name in names:
        extra = {"turns": 1, "samples": 8} if name == "halo" else {}
        result = solve(inst, name, seed=config.seed, **extra)
        sol, made, seconds = result.solution, result.method, result.runtime_s
        if polish_s > 0:
            warm_up(inst, "anytime")  # the polish's kernels, loaded before its clock
            tic = time.perf_counter()
            sol = polish(sol, Budget.seconds(polish_s), seed=config.seed)
            made, seconds = f"{made}+polish", seconds + time.perf_counter() - tic
        total += seconds
        if best is None or sol.makespan() < best[0].makespan():
            best = (sol, made)
    return *best, total


def oracle_result(
    config: SimConfig, method: str = "best", polish_s: float = 1.0, trace: bool = False
) -> OracleResult:
    """The offline oracle of ``config`` reported as an online result.

    Every robot follows its offline route from its depot at unit speed from ``t = 0``, and
    nothing else happens: ``config.hidden``, crashes and message loss are ignored (see the module
    docstring). The fields of ``SimResult`` are filled as follows:

    - ``makespan = makespan_local``: the offline makespan (longest closed route);
    - ``completion_time = completion_time_local``: when the last task is done (the longest
      route up to its last task);
    - ``tasks_completed = tasks_total = N``, ``complete`` true, statuses ``"ok"``;
    - ``replan_ms_mean = replan_ms_p95``: the **offline solve time** in milliseconds (all the
      methods tried together, see ``oracle_solve``), and ``replans = 1``;
    - messages, duplicate arrivals and targets taken by others: 0;
    - ``distance``: each robot's route length;
    - ``method``: the offline method kept, e.g. ``"sweep+polish"`` or
      ``"halo-greedy-samples8+polish"``.

    With ``trace``, the ``Trace`` has each robot's waypoints (depot at 0, every task of its
    route at its arrival time, depot at the route's length; a robot with no task stays at its
    depot, one waypoint) and the completions sorted by time.
    """
    scenario = Scenario.sample(config)
    sol, made, seconds = oracle_solve(config, method, polish_s, scenario)
    inst = sol.instance
    starts, ends = inst.robot_starts, inst.robot_depots
    m = inst.num_robots
    lengths = np.zeros(m)
    last_task = np.zeros(m)
    waypoints: list[list[tuple[float, float, float]]] = []
    completions: list[tuple[int, int, float, float, float]] = []
    for i, route in enumerate(sol.routes):
        start = starts[i]
        track = [(0.0, float(start[0]), float(start[1]))]
        if len(route):
            path = np.concatenate([start[None], inst.tasks[route], ends[i][None]])
            times = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
            for k, task in enumerate(route, start=1):
                x, y = float(path[k, 0]), float(path[k, 1])
                track.append((float(times[k]), x, y))
                completions.append((int(task), i, float(times[k]), x, y))
            track.append((float(times[-1]), float(ends[i][0]), float(ends[i][1])))
            lengths[i], last_task[i] = times[-1], times[-2]
        waypoints.append(track)
    completions.sort(key=lambda c: (c[2], c[0]))
    makespan = float(lengths.max())
    completion = float(last_task.max())
    ms = 1e3 * seconds
    return OracleResult(
        makespan=makespan,
        makespan_local=makespan,
        completion_time=completion,
        completion_time_local=completion,
        tasks_total=config.num_tasks,
        tasks_completed=config.num_tasks,
        complete=True,
        status="ok",
        status_local="ok",
        replan_ms_mean=ms,
        replan_ms_p95=ms,
        replans=1,
        messages=0,
        messages_delivered=0,
        duplicate_arrivals=0,
        targets_taken_by_others=0,
        distance=lengths,
        trace=Trace(scenario.tasks, scenario.depots, waypoints, completions) if trace else None,
        method=made,
    )
