"""``halo solve``, ``check``, ``map`` and ``generate``: one instance, every task known."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from halo_vrp.cli.args import field_flags, instance_options, positive_int
from halo_vrp.errors import HaloError


def add_commands(sub) -> None:
    """The offline commands' parsers."""
    from halo_vrp.generate import DEPOT_MODES, TASK_DISTRIBUTIONS
    from halo_vrp.methods import DEFAULT_METHOD, METHODS
    from halo_vrp.options import SolveOptions

    p = sub.add_parser("solve", help="solve offline min-max instances, write solve JSON")
    p.add_argument("instances", nargs="*", help=".vrp/.tsp/.npz files (none: a generated default)")
    instance_options(p)
    p.add_argument(
        "--method",
        choices=list(METHODS),
        help="; ".join(f"{name}: {m.help}" for name, m in METHODS.items())
        + f" (default: {DEFAULT_METHOD}, or one that takes asymmetric costs where they are)",
    )
    field_flags(p, SolveOptions, suppress=True)
    p.add_argument(
        "--options", metavar="FILE.toml", help="solve options by name; flags given beside it win"
    )
    p.add_argument("--output-dir", required=True)
    p.add_argument("--sol", action="store_true", help="also write VRPLIB .sol files")
    p.add_argument("--plot", action="store_true", help="also write a PNG of the routes")
    p.set_defaults(func=_cmd_solve)

    p = sub.add_parser("check", help="check a solve JSON against its instance's own costs")
    p.add_argument("instance", help="the .vrp/.tsp/.npz file that was solved")
    p.add_argument("solution", help="its solve JSON")
    instance_options(p)
    p.set_defaults(func=_cmd_check)

    _add_map(sub)

    p = sub.add_parser("generate", help="write random instances (.vrp files or an .npz batch)")
    p.add_argument("--tasks", type=positive_int, required=True)
    p.add_argument("--robots", type=positive_int, required=True)
    p.add_argument("--depot", choices=DEPOT_MODES, default="centre")
    p.add_argument("--distribution", choices=TASK_DISTRIBUTIONS, default="uniform")
    p.add_argument("--count", type=positive_int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output", required=True, help="a .vrp/.tsp file, an .npz, or a directory")
    p.set_defaults(func=_cmd_generate)


def _add_map(sub) -> None:
    from halo_vrp.cli.args import nonneg_float

    p = sub.add_parser("map", help="make an instance on a map: shortest paths as its costs")
    kinds = p.add_subparsers(dest="map_kind", required=True)
    for kind, text, source in (
        ("grid", "an occupancy grid: shelves and walls as obstacles", "a .png (dark cells are "
         "obstacles) or .npy (non-zero cells are) grid; default: a built-in warehouse floor"),
        ("road", "a road graph", "GraphML with x, y per vertex and length per edge (OSMnx)"),
    ):  # fmt: skip
        m = kinds.add_parser(kind, help=text)
        m.add_argument("map", nargs="?" if kind == "grid" else None, help=source)
        m.add_argument("--tasks", type=positive_int, required=True)
        m.add_argument("--robots", type=positive_int, required=True)
        m.add_argument("--service", type=nonneg_float, default=0.0, help="each task's service")
        m.add_argument("--depot", metavar="X,Y", help="depot position (default: front middle)")
        if kind == "grid":
            m.add_argument("--cell", type=float, default=1.0, help="side of a cell, map units")
        m.add_argument("--seed", type=int, default=0)
        m.add_argument("--output", required=True, help="the instance .npz, with its map")
        m.set_defaults(func=_cmd_map)


def read_instances(args: argparse.Namespace, paths: list[str], errors: list | None = None):
    """Every instance of ``paths`` with ``--speeds`` applied, each beside its file, as a list of
    ``(instance, path)``. ``errors``: a list that collects ``path: message`` for each file that
    cannot be read, the others read on; ``None``: the first such file raises."""
    from dataclasses import replace

    import numpy as np

    from halo_vrp import io

    instances = []
    for path in paths:
        try:
            read = io.read(path, args.robots, tsplib_rounding=args.tsplib_rounding)
            for inst in read:
                if args.speeds is not None:
                    m = inst.num_robots
                    speeds = args.speeds * m if len(args.speeds) == 1 else args.speeds
                    if len(speeds) != m:
                        raise HaloError(
                            f"{path}: --speeds gives {len(speeds)} speeds for {m} robots"
                        )
                    inst = replace(inst, speeds=np.asarray(speeds))
                instances.append((inst, path))
        except HaloError as exc:
            if errors is None:
                raise
            errors.append(str(exc))
    return instances


def _solve_options(args: argparse.Namespace):
    """The solve's options: the ``--options`` file's (default: ``SolveOptions()``'s), then
    every option flag given."""
    from dataclasses import fields, replace

    from halo_vrp.options import SolveOptions

    options = SolveOptions() if args.options is None else SolveOptions.from_toml(args.options)
    given = {f.name: getattr(args, f.name) for f in fields(SolveOptions) if hasattr(args, f.name)}
    return replace(options, **given)


def _cmd_solve(args: argparse.Namespace) -> int:
    """Solve every instance; each that fails gets its own error line and the others go on.
    The exit status is 2 when any failed."""
    from tqdm import tqdm

    from halo_vrp import io
    from halo_vrp.cli.args import output_dir
    from halo_vrp.generate import generate
    from halo_vrp.solve import solve

    options = _solve_options(args)
    errors: list[str] = []
    if args.instances:
        todo = read_instances(args, args.instances, errors)
    else:  # the embedded default: 100 tasks, 5 robots, where anytime starts from the network
        m = args.robots or 5
        todo = [(generate(100, m, seed=options.seed, name=f"default_n100_m{m}"), None)]
        print(f"no instance given: solving generated {todo[0][0].name}")
    out = output_dir(args.output_dir)
    if todo:
        _warm_up(todo, args.method, options, args.own_process)
    rows, replaced = [], 0
    for inst, source in tqdm(todo, desc="solving", unit="inst", disable=len(todo) < 2):
        try:
            result = solve(inst, args.method, options)
        except HaloError as exc:  # e.g. OR-Tools without a solution in time
            errors.append(f"{source or inst.name}: {exc}" if source else f"{inst.name}: {exc}")
            continue
        stem = f"{inst.name}.{result.method}"  # the method in the name: runs sit side by side
        replaced += (out / f"{stem}.json").exists()
        io.write_json(out / f"{stem}.json", result)
        if args.sol:
            io.write_sol(out / f"{stem}.sol", result.solution)
        if args.plot:
            from halo_vrp.plotting import save_solution_plot

            on_map = io.read_map(source) if source is not None else None
            picture = out / f"{stem}.png"
            save_solution_plot(result.solution, picture, on_map=on_map, method=result.method)
        sol = result.solution
        rows.append((inst.name, result.method, sol.makespan(), sol.lower_bound(), result.runtime_s))
    if rows:
        print(_table(rows))
        print(LOWER_BOUND_NOTE)
        again = f", replacing {replaced} of the same instance and method" if replaced else ""
        print(f"wrote {len(rows)} solution(s) to {out} as <instance>.<method>.json{again}")
    for line in errors:
        print(f"halo: error: {line}", file=sys.stderr)
    return 2 if errors else 0


def _warm_up(instances: list, method: str | None, options, own_process: bool) -> None:
    """Load (or, on first use, compile) the solve's kernels before its clock, behind a bar that
    moves when that takes a while. In the command's own process, solves that run on one thread
    take the ahead-of-time extension's kernels (the robot processes' own, built once), so that
    a warm ``sweep`` or ``halo`` solve loads no numba."""
    from halo_vrp import kernels
    from halo_vrp.cli.progress import compile_bar
    from halo_vrp.solve import warm_up
    from halo_vrp.threads import solve_threads

    serial = all(solve_threads(inst.num_tasks, options.threads) == 1 for inst, _ in instances)
    with compile_bar():
        if serial and own_process and not kernels.jit_has_run():
            kernels.use_ahead_of_time()
        warm_up(instances[0][0], method, options)


# the table's lower bound in words: its gap of tens of % is the bound's, not the routes'
LOWER_BOUND_NOTE = (
    "lower bd: the longest of the tasks' round trips from their nearest robot; weak when "
    "robots share many tasks, so the gap overstates the distance to the optimum"
)


def _table(rows: list[tuple[str, str, float, float, float]]) -> str:
    head = (
        f"{'instance':<28} {'method':<16} {'makespan':>12} {'lower bd':>12}"
        f" {'gap %':>7} {'time s':>8}"
    )
    lines = [head, "-" * len(head)]
    for name, method, mk, lb, t in rows:
        gap = 100.0 * (mk / lb - 1.0) if lb > 0 else 0.0
        lines.append(f"{name:<28} {method:<16} {mk:>12.4f} {lb:>12.4f} {gap:>7.2f} {t:>8.3f}")
    return "\n".join(lines)


def _cmd_check(args: argparse.Namespace) -> None:
    import json

    import numpy as np

    from halo_vrp.solution import Solution

    todo = read_instances(args, [args.instance])
    if len(todo) != 1:
        raise HaloError(f"{args.instance} holds {len(todo)} instances; check takes one")
    inst = todo[0][0]
    try:
        data = json.loads(Path(args.solution).read_text())
        routes = data["routes"]
        claimed = float(data["makespan"])
        claimed_lengths = np.asarray(data.get("route_lengths", []), dtype=np.float64)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise HaloError(f"{args.solution}: not a solve JSON ({type(exc).__name__})") from None
    row = {int(node): j for j, node in enumerate(inst.task_ids)}
    try:
        rows = [np.array([row[int(node)] for node in route], np.int64) for route in routes]
    except (KeyError, TypeError, ValueError):
        raise HaloError(f"{args.solution}: a route names a node that is no task") from None
    sol = Solution(inst, rows)
    sol.validate()
    makespan, lengths = sol.makespan(), sol.route_lengths()
    if not np.isclose(makespan, claimed, rtol=1e-6, atol=1e-9):
        raise HaloError(
            f"{args.solution}: makespan {claimed} claimed, {makespan} under the instance's costs"
        )
    if "route_lengths" in data:
        if claimed_lengths.shape != lengths.shape:
            raise HaloError(f"{args.solution}: {claimed_lengths.size} route lengths for "
                            f"{lengths.size} robots")  # fmt: skip
        off = ~np.isclose(lengths, claimed_lengths, rtol=1e-6, atol=1e-9)
        if off.any():
            i = int(np.argmax(off))
            raise HaloError(
                f"{args.solution}: robot {i}'s route length {claimed_lengths[i]} claimed, "
                f"{lengths[i]} under the instance's costs"
            )
    print(f"valid: every task once, makespan {makespan:.6f} recomputed from {args.instance}")


def _cmd_map(args: argparse.Namespace) -> None:
    from halo_vrp import io, maps

    if args.map_kind == "grid":
        blocked = maps.warehouse() if args.map is None else maps.read_grid(args.map)
        base = maps.grid_map(blocked, cell=args.cell)
    else:
        base = maps.read_road(args.map)
    out = Path(args.output)
    if out.suffix != ".npz":
        raise HaloError(f"--output must name an .npz file, got {out}")
    depot = None
    if args.depot is not None:
        try:
            depot = tuple(float(v) for v in args.depot.split(","))
        except ValueError:
            depot = ()
        if len(depot) != 2:
            raise HaloError(f"--depot takes X,Y, got {args.depot!r}")
    inst, on_map = maps.map_instance(
        base,
        args.tasks,
        args.robots,
        seed=args.seed,
        depot=depot,
        service=args.service,
        name=out.stem,
    )
    io.write_npz(out, [inst], on_map=on_map)
    kind = "symmetric" if inst.symmetric else "asymmetric"
    print(f"wrote {out}: {inst.num_tasks} tasks, {inst.num_robots} robots, {kind} shortest paths")


def _cmd_generate(args: argparse.Namespace) -> None:
    from halo_vrp import io
    from halo_vrp.cli.args import output_dir
    from halo_vrp.generate import generate

    out = Path(args.output)
    instances = [
        generate(
            args.tasks,
            args.robots,
            seed=args.seed + i,
            depot=args.depot,
            distribution=args.distribution,
        )
        for i in range(args.count)
    ]
    if out.suffix == ".npz":
        io.write_npz(out, instances)
        print(f"wrote {len(instances)} instance(s) to {out}")
        return
    if out.suffix in io.TEXT_SUFFIXES:
        if args.count != 1:
            raise HaloError("several instances need an .npz output or a directory")
        io.write_vrplib(out, instances[0])
        print(f"wrote {out}")
        return
    if out.suffix:
        raise HaloError(
            f"--output {out}: a .vrp/.tsp file, an .npz, or a directory (a name without a suffix)"
        )
    out = output_dir(out)
    for inst in instances:
        io.write_vrplib(out / f"{inst.name}.vrp", inst)
    print(f"wrote {len(instances)} instance(s) to {out}")
