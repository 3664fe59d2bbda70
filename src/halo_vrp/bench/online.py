"""``halo bench online``: the paper's Table II layout, a radio sweep and a fault report.

Every policy runs on the same scenarios (a scenario is fixed by fleet, task count, hidden share
and seed; the radii and faults do not change its draws), so columns compare side by side.
Runs are spread over worker processes, one thread each: a local pool or the tasks of a Ray
cluster (``halo_vrp.bench.engine``), with the same rows either way; replanning times are per
robot per replan and only comparable within one bench run.

Tables (means over seeds; ``completion / makespan`` per cell):

- ``table2``: fleets x hidden share at ``comm_radius = 0.05``, ``obs_radius = 0.3``;
- ``radio``: (10, 100), hidden 0, ``comm_radius`` across the connectivity threshold;
- ``faults``: (10, 100), hidden 0: none, 30 % message loss, 20 % robots crashing, both.
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections import defaultdict
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from halo_vrp.bench import partial as partial_file
from halo_vrp.bench.engine import make_engine
from halo_vrp.bench.provenance import header
from halo_vrp.errors import HaloError
from halo_vrp.online.policies.registry import BENCH_DEFAULT, NAMES

FLEETS = ((10, 100), (10, 500), (10, 1000), (50, 1000), (100, 1000))
HIDDEN = (0.0, 0.25, 0.5)
# every name the tables know, in column order, and those the bench runs unless told
POLICIES = NAMES
DEFAULT_POLICIES = BENCH_DEFAULT
COMM_RADII = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
FAULTS = {"none": (0.0, 0.0), "loss 30%": (0.3, 0.0), "crash 20%": (0.0, 0.2), "both": (0.3, 0.2)}
# The central OR-Tools receding horizon re-solves at every completion with a 0.2 s limit: about
# 30 s per (10, 100) run, and at 500 tasks and more its first solution does not come in time.
# It runs on the fleets up to this many tasks and not in the fault table.
ORTOOLS_MAX_TASKS = 100
MEASURES = (
    "completion_time",
    "makespan",
    "makespan_local",
    "tasks_completed",
    "complete",
    "replan_ms_mean",
    "replan_ms_p95",
    "messages",
    "duplicate_arrivals",
    "targets_taken_by_others",
)


@dataclass(frozen=True)
class Run:
    """One simulation of the bench."""

    table: str
    robots: int
    tasks: int
    hidden: float
    comm_radius: float
    fault: str
    policy: str
    seed: int


def plan_runs(
    seeds: int,
    policies=DEFAULT_POLICIES,
    fleets=FLEETS,
    hidden=HIDDEN,
    comm_radii=COMM_RADII,
    faults=tuple(FAULTS),
    radio_policies=("roster", "halo", "halo-local", "own-route", "cbba"),
) -> list[Run]:
    """Every run of the three tables; the radio and fault tables use (10, 100), hidden 0."""
    runs = [
        Run("table2", m, n, h, 0.05, "none", p, s)
        for m, n in fleets
        for h in hidden
        for p in policies
        if p != "ortools-rh" or n <= ORTOOLS_MAX_TASKS
        for s in range(seeds)
    ]
    runs += [
        Run("radio", 10, 100, 0.0, radius, "none", p, s)
        for radius in comm_radii
        for p in policies
        if p in radio_policies
        for s in range(seeds)
    ]
    runs += [
        Run("faults", 10, 100, 0.0, 0.05, f, p, s)
        for f in faults
        if f != "none"
        for p in policies
        # the oracle ignores faults; the central horizons know every task (ORTOOLS_MAX_TASKS)
        if p not in ("oracle", "ortools-rh", "polish-rh")
        for s in range(seeds)
    ]
    return runs


def run_one(run: Run) -> dict:
    """Simulate ``run`` and return its CSV row."""
    from halo_vrp.online import SimConfig, get_policy, simulate
    from halo_vrp.online.oracle import oracle_result

    loss, crash = FAULTS[run.fault]
    config = SimConfig(
        run.robots,
        run.tasks,
        hidden=run.hidden,
        comm_radius=run.comm_radius,
        message_loss=loss,
        crash_fraction=crash,
        seed=run.seed,
    )
    start = time.perf_counter()
    if run.policy == "oracle":
        result = oracle_result(config)
    else:
        result = simulate(config, get_policy(run.policy))
    row = asdict(run)
    full = result.to_dict()
    row.update({k: full[k] for k in MEASURES})
    row["wall_s"] = round(time.perf_counter() - start, 3)
    return row


def _run_of(row: dict) -> Run:
    return Run(**{f.name: row[f.name] for f in fields(Run)})


def read_partial(path: str | Path) -> list[dict]:
    """The rows of a killed bench's ``online.partial.csv`` (or of an ``online.csv``), typed
    as ``run_one`` returns them; a last row cut short by the kill is dropped."""
    return partial_file.read_partial(path)


def bench_online(
    out_dir: str | Path,
    seeds: int = 20,
    jobs: int | None = None,
    progress: bool = True,
    resume: bool = False,
    command: str = "",
    engine: str = "local",
    address: str | None = None,
    **plan,
) -> list[dict]:
    """Run the bench, write ``online.csv`` and ``online.md`` into ``out_dir``, return the rows.

    ``command``: the command line named in the markdown's header (default: this call).
    ``engine``: ``local`` (a pool of ``jobs`` processes, default 2) or ``ray`` (a Ray task per
    run on the cluster at ``address``; see ``RayEngine``).

    Rows are appended to ``out_dir/online.partial.csv`` as runs finish; ``resume`` continues a
    killed bench from it (the runs it holds are not run again; give the same options), and
    without ``resume`` an existing one is an error rather than lost work.
    """
    if seeds < 1:
        raise HaloError(f"seeds must be at least 1, got {seeds}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = plan_runs(seeds, **plan)
    partial = out / "online.partial.csv"
    done = partial_file.resumable(partial, resume, _run_of, set(runs))
    finished = {_run_of(r) for r in done}
    todo = [r for r in runs if r not in finished]
    if engine == "local":
        jobs = jobs or min(os.cpu_count() or 1, 2)
    # the biggest runs first, so the workers' tail is short
    order = sorted(todo, key=lambda r: -r.robots * r.tasks)
    start = time.perf_counter()
    with make_engine(engine, jobs, address) as workers:
        rows = partial_file.collect(
            workers,
            run_one,
            order,
            partial,
            done,
            key=_run_of,
            desc="bench online",
            progress=progress,
            label=lambda row: f"{row['policy']} {row['robots']}x{row['tasks']}",
        )
        where = workers.describe()
    partial.unlink()
    wall = time.perf_counter() - start
    rows.sort(
        key=lambda r: tuple(
            r[k]
            for k in (
                "table",
                "robots",
                "tasks",
                "hidden",
                "comm_radius",
                "fault",
                "policy",
                "seed",
            )
        )
    )
    with (out / "online.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    command = command or f"bench_online(seeds={seeds}, {plan})"
    (out / "online.md").write_text(markdown(rows, wall, where, len(done), command))
    return rows


def _mean(rows: list[dict], key: str) -> float:
    vals = [r[key] for r in rows if r[key] is not None]
    return float(np.mean(vals)) if len(vals) == len(rows) and vals else math.nan


def _cell(rows: list[dict]) -> str:
    if not rows:
        return ""
    c, m = _mean(rows, "completion_time"), _mean(rows, "makespan")
    bad = sum(not r["complete"] for r in rows)
    flag = f" ({bad} incomplete)" if bad else ""
    return f"{c:.3f} / {m:.3f}{flag}"


def markdown(
    rows: list[dict], wall: float, jobs: int | str, resumed: int = 0, command: str = ""
) -> str:
    """The three tables, replanning times and the headline ratios as markdown.

    ``wall``: this invocation's wall time; ``jobs``: where the runs ran (a count of local
    worker processes, or the engine's own words); ``resumed``: runs it took over from a killed
    one; ``command``: the command line named in the header.
    """
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        groups[
            (
                r["table"],
                r["robots"],
                r["tasks"],
                r["hidden"],
                r["comm_radius"],
                r["fault"],
                r["policy"],
            )
        ].append(r)
    policies = [p for p in POLICIES if any(r["policy"] == p for r in rows)]
    seeds = max(len(v) for v in groups.values())
    cpu = sum(r["wall_s"] for r in rows) / 60
    where = f"{jobs} worker processes (one thread each)" if isinstance(jobs, int) else jobs
    took = f"{wall / 60:.1f} min wall on {where}"
    if resumed:
        took += f", {resumed} of them resumed from a killed run (not in that time)"
    lines = [
        "# Online bench (`halo bench online`)",
        "",
        *(header(command) if command else []),
        "",
        f"{len(rows)} runs, {seeds} seeds per cell, {took}; the runs' own times sum to "
        f"{cpu:.1f} min. Cells: mean `completion_time / makespan` (makespan: every robot home, "
        "with the mission-complete beacon). Same scenarios in every column.",
    ]
    for section in (_table2, _replan_times, _time_spent, _radio_sweep, _faults, _oracle):
        lines += section(rows, groups, policies)
    return "\n".join(lines) + "\n"


def _columns(first: str, policies: list[str]) -> list[str]:
    """A table's head: the columns ``first`` (``|``-separated), then one per policy."""
    fixed = first.count("|") + 1
    return [
        f"| {first} | " + " | ".join(policies) + " |",
        "|---" * fixed + "|" + "---|" * len(policies),
    ]


def _table2(rows, groups, policies) -> list[str]:
    """Table II's layout, with the beacon and without it."""
    lines = [
        "",
        "## Table II layout (comm_radius 0.05, obs_radius 0.3)",
        "",
        *_columns("robots | tasks | hidden", policies),
    ]
    keys = sorted({k[1:4] for k in groups if k[0] == "table2"})
    for m, n, h in keys:
        cells = [_cell(groups.get(("table2", m, n, h, 0.05, "none", p), [])) for p in policies]
        lines.append(f"| {m} | {n} | {h:g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Table II, the mission's end without the beacon: mean `makespan_local`",
        "",
        "Every robot home by the local rule (module `halo_vrp.online.world`); "
        "`(k not home)`: runs that did not end so, left out of the mean.",
        "",
        *_columns("robots | tasks | hidden", policies),
    ]
    for m, n, h in keys:
        cells = []
        for p in policies:
            rs = groups.get(("table2", m, n, h, 0.05, "none", p), [])
            home = [r["makespan_local"] for r in rs if r["makespan_local"] is not None]
            flag = f" ({len(rs) - len(home)} not home)" if len(home) < len(rs) else ""
            cells.append(f"{np.mean(home):.3f}{flag}" if home else ("none home" if rs else ""))
        lines.append(f"| {m} | {n} | {h:g} | " + " | ".join(cells) + " |")
    return lines


def _replan_times(rows, groups, policies) -> list[str]:
    lines = ["", "## Replanning time per robot per replan, ms (mean / p95), Table II runs", ""]
    lines += _columns("robots | tasks", policies)
    for m, n in sorted({k[1:3] for k in groups if k[0] == "table2"}):
        cells = []
        for p in policies:
            rs = [
                r
                for k, v in groups.items()
                if k[0] == "table2" and k[1:3] == (m, n) and k[6] == p
                for r in v
            ]
            cells.append(
                f"{_mean(rs, 'replan_ms_mean'):.2f} / {_mean(rs, 'replan_ms_p95'):.2f}"
                if rs
                else ""
            )
        lines.append(f"| {m} | {n} | " + " | ".join(cells) + " |")
    return lines


def _time_spent(rows, groups, policies) -> list[str]:
    lines = [
        "",
        "## Where the time goes: the runs' own seconds (one thread each), Table II runs",
        "",
        *_columns("robots | tasks", policies),
    ]
    fleets = sorted({k[1:3] for k in groups if k[0] == "table2"})
    spent = defaultdict(float)
    for r in rows:
        if r["table"] == "table2":
            spent[(r["robots"], r["tasks"], r["policy"])] += r["wall_s"]
    for fleet in [*fleets, None]:  # None: every fleet
        cells = []
        for p in policies:
            own = [v for (m, n, q), v in spent.items() if q == p and fleet in (None, (m, n))]
            cells.append(f"{sum(own):.0f}" if own else "")  # blank: the policy did not run there

        label = "all | " if fleet is None else f"{fleet[0]} | {fleet[1]}"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _radio_sweep(rows, groups, policies) -> list[str]:
    radii = sorted({k[4] for k in groups if k[0] == "radio"})
    if not radii:
        return []
    tp = [p for p in policies if any(k[0] == "radio" and k[6] == p for k in groups)]
    lines = ["", "## Radio sweep (10 robots, 100 tasks, hidden 0, obs_radius 0.3)", ""]
    lines += _columns("comm_radius | mean radio neighbours", tp)
    for c in radii:
        cells = [_cell(groups.get(("radio", 10, 100, 0.0, c, "none", p), [])) for p in tp]
        lines.append(f"| {c:g} | {9 * math.pi * c**2:.2f} | " + " | ".join(cells) + " |")
    return lines


def _faults(rows, groups, policies) -> list[str]:
    fl = [f for f in FAULTS if f == "none" or any(k[0] == "faults" and k[5] == f for k in groups)]
    if len(fl) <= 1:
        return []
    fp = [p for p in policies if p != "oracle"]
    lines = [
        "",
        "## Faults (10 robots, 100 tasks, hidden 0)",
        "",
        "Cells: completion / makespan (runs with every task done / runs).",
        "",
        *_columns("fault", fp),
    ]
    for f in fl:
        cells = []
        for p in fp:
            rs = (
                groups.get(("table2", 10, 100, 0.0, 0.05, "none", p), [])
                if f == "none"
                else groups.get(("faults", 10, 100, 0.0, 0.05, f, p), [])
            )
            done = sum(r["tasks_completed"] == r["tasks"] for r in rs)
            cells.append(f"{_cell(rs)} ({done}/{len(rs)})" if rs else "")
        lines.append(f"| {f} | " + " | ".join(cells) + " |")
    return lines


def _oracle(rows, groups, policies) -> list[str]:
    oracle = groups.get(("table2", 10, 100, 0.0, 0.05, "none", "oracle"))
    if not oracle:
        return []
    om = _mean(oracle, "makespan")
    lines = ["", f"## Against the oracle at (10, 100), hidden 0 (oracle makespan {om:.3f})", ""]
    lines += [
        "| policy | completion / oracle | makespan / oracle | makespan hidden 50 % / 0 % |",
        "|---|---|---|---|",
    ]
    for p in policies:
        if p == "oracle":
            continue
        rs = groups.get(("table2", 10, 100, 0.0, 0.05, "none", p), [])
        r50 = groups.get(("table2", 10, 100, 0.5, 0.05, "none", p), [])
        if rs:
            m0 = _mean(rs, "makespan")
            h50 = f"{_mean(r50, 'makespan') / m0:.3f}" if r50 else ""
            lines.append(
                f"| {p} | {_mean(rs, 'completion_time') / om:.3f} | {m0 / om:.3f} | {h50} |"
            )
    return lines
