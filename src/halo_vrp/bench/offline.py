"""``halo bench offline``: every method on the same instances, CSV and markdown side by side.

A run is one instance solved by one method row. By default the runs go one after the other in
this process; ``jobs`` local worker processes or a Ray cluster (``halo_vrp.bench.engine``)
give the same rows (the same makespans for the deterministic methods; the times differ).
Rows are appended to ``<suite>.partial.csv`` as runs finish, for ``resume``.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from halo_vrp.bench import partial as partial_file
from halo_vrp.bench.engine import make_engine
from halo_vrp.bench.provenance import header
from halo_vrp.bench.suites import SUITES, Setting
from halo_vrp.errors import HaloError
from halo_vrp.instance import Instance
from halo_vrp.methods import METHODS
from halo_vrp.options import SolveOptions


@dataclass(frozen=True)
class MethodRow:
    """A benchmarked configuration: a solve method, its options, and a polish after it.

    ``at_sweep``: the budget (``time_limit``) is the sweep's own time on the same instance,
    measured just before. ``polish_s`` -1: ``polish_budget(n)``. A polish after a construction
    shows what each of the two adds; ``anytime`` is the two in one budget.
    """

    method: str
    options: SolveOptions = SolveOptions()
    at_sweep: bool = False
    polish_s: float = 0.0


def over_budget(runtime_s: float, budget_s: float) -> bool:
    """Whether a run overran its budget by more than 20 % plus 5 ms (the set-up and a last
    pass that no clock interrupts)."""
    return runtime_s > 1.2 * budget_s + 0.005


def polish_budget(num_tasks: int) -> float:
    """Polish seconds scaled with size: 0.5 s at 100 tasks, 1.5 s from 1000 tasks on."""
    return float(np.clip(num_tasks / 1000 * 1.5, 0.5, 1.5))


ROWS = {
    "sweep": MethodRow("sweep"),
    "sweep+polish": MethodRow("sweep", polish_s=-1.0),
    # the paper's network as published, decoded as published (no load feedback)
    "halo-paper": MethodRow("halo", SolveOptions(model="paper", turns=1, load_rounds=0)),
    "halo-greedy": MethodRow("halo", SolveOptions(turns=1)),
    "halo": MethodRow("halo"),
    "halo+polish": MethodRow("halo", polish_s=-1.0),
    "anytime@sweep": MethodRow("anytime", at_sweep=True),
}


def method_row(name: str) -> MethodRow:
    """The row ``name``: one of ``ROWS``, or ``<method>-<S>s`` for a method that runs within
    a budget (``anytime-0.05s``, ``ortools-1s``) with a budget of ``S`` seconds."""
    if name in ROWS:
        return ROWS[name]
    method, _, budget = name.partition("-")
    try:
        seconds = float(budget.removesuffix("s")) if budget.endswith("s") else -1.0
    except ValueError:
        seconds = -1.0
    budgeted = [m for m, record in METHODS.items() if record.budgeted]
    if method not in budgeted or not 0 < seconds < float("inf"):
        raise HaloError(
            f"unknown method row {name!r}; choose from {', '.join(ROWS)}, or "
            f"{', '.join(f'{m}-<S>s' for m in budgeted)} with a budget of S seconds"
        )
    return MethodRow(method, SolveOptions(time_limit=seconds))


DEFAULT_ROWS = (
    "ortools-1s",
    "sweep",
    "sweep+polish",
    "halo-paper",
    "halo-greedy",
    "halo",
    "halo+polish",
    "anytime@sweep",
    "anytime-1s",
)


@dataclass(frozen=True)
class OfflineRun:
    """One run of the suite: ``instance`` of ``setting`` solved by the method row ``name``."""

    suite: str
    setting: str
    instance: Instance
    name: str
    seed: int

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.setting, self.instance.name, self.name)


TEXT = ("suite", "setting", "instance", "method", "failed")  # the columns that hold strings


def _key(record: dict) -> tuple[str, str, str]:
    return (record["setting"], record["instance"], record["method"])


def run_one(run: OfflineRun) -> dict:
    """Solve ``run`` and return its CSV row (``failed``: the error of a method that gave no
    solution, empty otherwise)."""
    from halo_vrp.baselines import polish
    from halo_vrp.budget import Budget
    from halo_vrp.solve import solve, warm_up

    inst, row = run.instance, method_row(run.name)
    polish_s = polish_budget(inst.num_tasks) if row.polish_s < 0 else row.polish_s
    record = {
        "suite": run.suite,
        "setting": run.setting,
        "instance": inst.name,
        "method": run.name,
        "makespan": float("nan"),
        "lower_bound": inst.lower_bound(),
        "runtime_s": float("nan"),
        "budget_s": float("nan"),
        "empty_routes": 0,
        "failed": "",
    }
    try:
        options = replace(row.options, seed=run.seed)
        if row.at_sweep:
            options = replace(options, time_limit=solve(inst, "sweep").runtime_s)
        if METHODS[row.method].budgeted:
            record["budget_s"] = options.time_limit
        result = solve(inst, row.method, options)
        sol, seconds = result.solution, result.runtime_s
        if polish_s > 0:
            warm_up(inst, "anytime")  # the polish's kernels, loaded before its clock
            tic = time.perf_counter()
            sol = polish(sol, Budget.seconds(polish_s), seed=run.seed)
            seconds += time.perf_counter() - tic
    except HaloError as exc:  # e.g. OR-Tools without a solution in time
        record["failed"] = str(exc)
    else:
        record["makespan"] = sol.makespan()
        record["runtime_s"] = seconds
        record["empty_routes"] = sum(len(r) == 0 for r in sol.routes)
    return record


def run_offline(
    suite: str,
    data_dir: Path,
    out_dir: Path,
    methods: list[str] | None = None,
    instances: int | None = None,
    settings: list[str] | None = None,
    seed: int = 0,
    command: str = "",
    engine: str = "local",
    jobs: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> Path:
    """Run a suite, write ``out_dir/<suite>.csv`` (one line per run) and ``<suite>.md``.

    ``command``: the command line named in the markdown's header (default: this call).
    ``engine``, ``jobs``, ``address``: where the runs go (``make_engine``; ``local`` without
    ``jobs``: this process, one run after the other).
    ``resume``: continue a killed bench from ``<suite>.partial.csv`` (same options).
    ``settings``: the labels of the settings to run (default: all of the suite).
    """
    if suite not in SUITES:
        raise HaloError(f"unknown suite {suite!r}; choose from {', '.join(sorted(SUITES))}")
    names = list(methods or DEFAULT_ROWS)
    for name in names:
        method_row(name)  # an unknown row stops here, before any run
    chosen = settings
    settings = SUITES[suite](data_dir, instances, seed)
    if chosen is not None:
        labels = [s.label for s in settings]
        unknown = [label for label in chosen if label not in labels]
        if unknown:
            raise HaloError(
                f"suite {suite} has no setting {unknown[0]!r}; choose from {', '.join(labels)}"
            )
        settings = [s for s in settings if s.label in chosen]
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = [
        OfflineRun(suite, setting.label, inst, name, seed)
        for setting in settings
        for inst in setting.instances
        for name in names
    ]
    position = {run.key: i for i, run in enumerate(runs)}
    partial = out_dir / f"{suite}.partial.csv"
    done = partial_file.resumable(partial, resume, _key, set(position), TEXT)
    finished = {_key(r) for r in done}
    todo = [run for run in runs if run.key not in finished]
    start = time.perf_counter()
    with make_engine(engine, jobs, address) as workers:
        records = partial_file.collect(
            workers,
            run_one,
            todo,
            partial,
            done,
            key=_key,
            desc=f"bench {suite}",
            progress=progress,
        )
        where = workers.describe()
    took = f"{len(records)} runs; this invocation took {time.perf_counter() - start:.1f} s wall on "
    took += where + (f", {len(done)} runs resumed from a killed one" if done else "")
    records.sort(key=lambda r: position[_key(r)])  # the suite's order, whoever finished first
    csv_path = out_dir / f"{suite}.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    md_path = out_dir / f"{suite}.md"
    command = command or f"run_offline({suite!r}, methods={names}, instances={instances})"
    md_path.write_text(markdown_table(suite, settings, names, records, command, took))
    partial.unlink()
    return md_path


def markdown_table(
    suite: str,
    settings: list[Setting],
    names: list[str],
    records: list[dict],
    command: str,
    took: str = "",
) -> str:
    """Mean makespan (mean seconds) per setting and method, lower bound and references beside.

    ``took``: a sentence on where and how long the runs ran (none when empty).
    """
    refs = sorted({key for s in settings for key in s.references})
    head = ["setting", "instances", "lower bound", *names, *refs]
    lines = [
        f"# Offline suite `{suite}`",
        "",
        *header(command),
        "",
        *([took + ".", ""] if took else []),
        "Mean makespan (mean wall seconds per instance); lower bound max_j min_i (|l_i - t_j| +"
        " |t_j - d_i|); [k empty]: routes left unused; [k over budget]: runs past 1.2 times"
        " their time budget plus 5 ms; x: no solution (k of the instances"
        " failed); *: below the best known value listed (that value was not optimal).",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for setting in settings:
        rows = [r for r in records if r["setting"] == setting.label]
        cells = [setting.label, str(len(setting.instances))]
        cells.append(f"{np.mean([r['lower_bound'] for r in rows if r['method'] == names[0]]):.4f}")
        for name in names:
            mine = [r for r in rows if r["method"] == name]
            ok = [r for r in mine if not r["failed"]]
            failed = len(mine) - len(ok)
            if not ok:
                cells.append("x")
                continue
            mk = np.mean([r["makespan"] for r in ok])
            t = np.mean([r["runtime_s"] for r in ok])
            empty = sum(r["empty_routes"] for r in ok)
            late = sum(over_budget(r["runtime_s"], r["budget_s"]) for r in ok)
            cell = f"{mk:.4f} ({t:.2f}s)" + (f" [{empty} empty]" if empty else "")
            cell += f" [{late} over budget]" if late else ""
            best = setting.references.get("best known")
            # best known values are listed to 2 decimals, or rounded to integers: beyond that
            margin = 0.5 if best is not None and float(best).is_integer() else 0.005
            if best is not None and not failed and mk < best - margin:
                cell += " *"
            cells.append(cell + (f" x{failed}" if failed else ""))
        cells += [f"{setting.references[k]:.4f}" if k in setting.references else "" for k in refs]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
