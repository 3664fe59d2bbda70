"""The halo command line: solve, check, map, generate, train, simulate and bench.

Library code never prints; this module does. Every ``HaloError`` becomes one line on
stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from halo_vrp.errors import HaloError

# the online policy names, oracle included, in the bench's column order (a light import)
from halo_vrp.online.policies.registry import NAMES as SIM_POLICIES
from halo_vrp.online.policies.registry import describe as describe_policies

# halo_vrp.train.RECIPES and halo_vrp.train.reinforce.BASELINES, spelt out to keep torch out of
# `halo --help` (a test checks that they agree)
TRAIN_RECIPES = ("default", "paper", "online-base", "online")
TRAIN_BASELINES = ("instance", "batch")


def default_benchmarks() -> Path:
    """``../shared/benchmarks`` beside the working directory or beside the repository."""
    for root in (Path.cwd().parent, Path(__file__).resolve().parents[3]):
        if (root / "shared" / "benchmarks").is_dir():
            return root / "shared" / "benchmarks"
    return Path("../shared/benchmarks")


def _int_at_least(minimum: int):
    """An argparse type: an integer of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1)
_nonneg_int = _int_at_least(0)


def _nonneg_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = _nonneg_float(text)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
    return value


def _speeds(text: str) -> list[float]:
    """An argparse type: comma-separated positive speeds."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None
    if not all(v > 0 and v < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"speeds must be positive and finite, got {text}")
    return values


def _read_instances(args: argparse.Namespace, paths: list[str]) -> list[tuple]:
    """Every instance of ``paths`` with ``--speeds`` applied, each beside its file."""
    from dataclasses import replace

    import numpy as np

    from halo_vrp import io

    instances = []
    for path in paths:
        for inst in io.read(path, args.robots, tsplib_rounding=args.tsplib_rounding):
            if args.speeds is not None:
                speeds = args.speeds * inst.num_robots if len(args.speeds) == 1 else args.speeds
                if len(speeds) != inst.num_robots:
                    raise HaloError(
                        f"--speeds gives {len(speeds)} speeds for {inst.num_robots} robots"
                    )
                inst = replace(inst, speeds=np.asarray(speeds))
            instances.append((inst, path))
    return instances


def _cmd_solve(args: argparse.Namespace) -> None:
    from tqdm import tqdm

    from halo_vrp import io
    from halo_vrp.generate import generate
    from halo_vrp.solve import solve

    if args.instances:
        todo = _read_instances(args, args.instances)
    else:  # the embedded default: 100 tasks, 5 robots, where anytime starts from the network
        m = args.robots or 5
        todo = [(generate(100, m, seed=args.seed, name=f"default_n100_m{m}"), None)]
        print(f"no instance given: solving generated {todo[0][0].name}")
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    options = {
        "time_limit_s": args.time_limit,
        "iterations": args.iterations,
        "seed": args.seed,
        "turns": args.turns,
        "samples": args.samples,
        "model": args.model,
        "load_rounds": args.load_rounds,
        "threads": args.threads,
    }
    _warm_up(todo[0][0], args.method, options)
    rows, replaced = [], 0
    for inst, source in tqdm(todo, desc="solving", unit="inst", disable=len(todo) < 2):
        sol = solve(inst, args.method, **options)
        stem = f"{inst.name}.{sol.method}"  # the method in the name: runs sit side by side
        replaced += (out / f"{stem}.json").exists()
        io.write_json(out / f"{stem}.json", sol)
        if args.sol:
            io.write_sol(out / f"{stem}.sol", sol)
        if args.plot:
            from halo_vrp.plotting import save_solution_plot

            on_map = io.read_map(source) if source is not None else None
            save_solution_plot(sol, out / f"{stem}.png", on_map=on_map)
        lb = sol.lower_bound()
        rows.append((inst.name, sol.method, sol.makespan(), lb, sol.runtime_s))
    print(_table(rows))
    again = f", replacing {replaced} of the same instance and method" if replaced else ""
    print(f"wrote {len(rows)} solution(s) to {out} as <instance>.<method>.json{again}")


def _warm_up(instance, method: str | None, options: dict) -> None:
    """Load (or, on first use, compile) the solve's kernels before its clock, and say so when
    numba has nothing cached yet: that takes about a minute, once per installation."""
    from tqdm import tqdm

    from halo_vrp.routing import numba_router
    from halo_vrp.solve import warm_up

    cache = Path(numba_router.__file__).parent / "__pycache__"
    fresh = not any(cache.glob("numba_router.*.nbi"))
    text = "first use: numba compiles its kernels, once per installation (about a minute)"
    with tqdm(desc=text, unit="step", disable=not fresh, leave=False) as bar:

        def step(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        warm_up(instance, method, progress=step, **options)


def _cmd_check(args: argparse.Namespace) -> None:
    import json

    import numpy as np

    from halo_vrp.solution import Solution

    todo = _read_instances(args, [args.instance])
    if len(todo) != 1:
        raise HaloError(f"{args.instance} holds {len(todo)} instances; check takes one")
    inst = todo[0][0]
    try:
        data = json.loads(Path(args.solution).read_text())
        routes = data["routes"]
        claimed = float(data["makespan"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise HaloError(f"{args.solution}: not a solve JSON ({type(exc).__name__})") from None
    row = {int(node): j for j, node in enumerate(inst.task_ids)}
    try:
        rows = [np.array([row[int(node)] for node in route], np.int64) for route in routes]
    except (KeyError, TypeError, ValueError):
        raise HaloError(f"{args.solution}: a route names a node that is no task") from None
    sol = Solution(inst, rows)
    sol.validate()
    makespan = sol.makespan()
    if not np.isclose(makespan, claimed, rtol=1e-6, atol=1e-9):
        raise HaloError(
            f"{args.solution}: makespan {claimed} claimed, {makespan} under the instance's costs"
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


def _cmd_generate(args: argparse.Namespace) -> None:
    from halo_vrp import io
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
    out.mkdir(parents=True, exist_ok=True)
    for inst in instances:
        io.write_vrplib(out / f"{inst.name}.vrp", inst)
    print(f"wrote {len(instances)} instance(s) to {out}")


def _robot_ids(text: str) -> list[int]:
    """``--ids``: ``I`` or ``A-B`` (inclusive)."""
    first, _, last = text.partition("-")
    try:
        a, b = int(first), int(last or first)
    except ValueError:
        raise argparse.ArgumentTypeError(f"takes I or A-B, got {text!r}") from None
    if a < 0 or b < a:
        raise argparse.ArgumentTypeError(f"takes I or A-B with 0 <= A <= B, got {text!r}")
    return list(range(a, b + 1))


def _cmd_world(args: argparse.Namespace) -> None:
    import numpy as np

    from halo_vrp.online.runtime.world_node import world_command

    hz = None if args.lockstep else args.hz
    latency = world_command(args.mission, args.connect, args.json, args.trace, args.deadline, hz)
    print(f"wrote {args.json}", file=sys.stderr)
    if hz is not None and latency:
        p50, p95 = np.percentile(latency, [50, 95])
        print(
            f"answer latency (inbox to plan): p50 {p50:.1f} ms, p95 {p95:.1f} ms", file=sys.stderr
        )


def _cmd_robot(args: argparse.Namespace) -> None:
    from halo_vrp.online.runtime.mission import Mission
    from halo_vrp.online.runtime.robot_node import run_robots

    ids = args.ids
    if ids is None:
        raise HaloError("name the robots: --id I or --ids A-B")
    m = Mission.read(args.mission).config.num_robots
    if max(ids) >= m:
        raise HaloError(f"robot {max(ids)} is not in a mission of {m} robots")
    run_robots(args.mission, ids, args.connect)


def _cmd_mission(args: argparse.Namespace) -> None:
    from halo_vrp.online.runtime.launch import run_mission
    from halo_vrp.online.runtime.mission import Mission

    mission = Mission.new(_sim_config(args), args.policy, name=args.name)
    if args.write_mission:
        mission.write(args.write_mission)
        print(f"wrote {args.write_mission}")
        return
    if args.json is None:
        raise HaloError("--json is required (or --write-mission)")
    hz = None if args.lockstep else args.hz
    run_mission(
        mission, args.json, processes=args.processes, trace_path=args.trace,
        deadline=args.deadline, hz=hz,
    )  # fmt: skip


def _cmd_router(args: argparse.Namespace) -> None:
    import time

    from halo_vrp.online.runtime.transport import open_session

    session = open_session(args.listen, mode="router", listen=True)
    print(f"a Zenoh router listens on {args.listen} (Ctrl-C stops it)")
    try:
        while True:
            time.sleep(3600)
    finally:
        session.close()


def _deadline_option(p: argparse.ArgumentParser) -> None:
    """The world's pace: lock-step or a tick rate, and how long a robot may stay silent."""
    from halo_vrp.online.runtime import DEADLINE_S

    pace = p.add_mutually_exclusive_group()
    pace.add_argument(
        "--lockstep", action="store_true", help="the world waits for every robot each step"
    )
    pace.add_argument(
        "--hz", type=_positive_float, default=10.0,
        help="real time: steps a second; a late robot keeps its last plan (default: %(default)s)",
    )  # fmt: skip

    p.add_argument(
        "--deadline", type=_positive_float, default=DEADLINE_S,
        help="seconds the world waits for a robot each phase; a robot silent that long is "
        "taken for crashed (default: %(default)s)",
    )  # fmt: skip


def _mission_options(p: argparse.ArgumentParser) -> None:
    """The options of one online mission (``SimConfig``) and its policy."""
    p.add_argument("--robots", type=_positive_int, required=True)
    p.add_argument("--tasks", type=_positive_int, required=True)
    p.add_argument("--hidden", type=_unit_float, default=0.0, help="share of hidden tasks")
    p.add_argument("--comm-radius", type=_nonneg_float, default=0.05, help="tau")
    p.add_argument("--obs-radius", type=_nonneg_float, default=0.3, help="r")
    p.add_argument("--policy", choices=SIM_POLICIES, default="roster", help=describe_policies())
    p.add_argument("--message-loss", type=_unit_float, default=0.0)
    p.add_argument("--crash-fraction", type=_unit_float, default=0.0)
    p.add_argument("--seed", type=int, default=0)


def _cmd_bench(args: argparse.Namespace) -> None:
    from halo_vrp.bench.offline import run_offline

    run_offline(
        suite=args.suite,
        data_dir=Path(args.data),
        out_dir=Path(args.output_dir),
        methods=args.methods.split(",") if args.methods else None,
        instances=args.instances,
        settings=args.settings.split(",") if args.settings else None,
        seed=args.seed,
        command=args.command_line,
        engine=args.engine,
        jobs=args.jobs,
        address=args.address,
        resume=args.resume,
    )


def _cmd_train(args: argparse.Namespace) -> None:
    from halo_vrp.train import TrainConfig, train
    from halo_vrp.train.distributed import process_group

    overrides = {"seed": args.seed}
    for key in ("steps", "batch_size", "samples", "threads", "baseline"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    make = TrainConfig.quick if args.quick else TrainConfig.named
    config = make(args.config, **overrides)
    # under torchrun: one rank of a data-parallel run (rank 0 shows progress and prints)
    with process_group(args.device) as world:
        final = train(
            config, Path(args.output_dir), resume=args.resume, progress=True, device=args.device
        )
        if world.is_main:
            print(f"weights: {final}")


def _sim_config(args: argparse.Namespace):
    from halo_vrp.online import SimConfig

    return SimConfig(
        num_robots=args.robots,
        num_tasks=args.tasks,
        hidden=args.hidden,
        comm_radius=args.comm_radius,
        obs_radius=args.obs_radius,
        message_loss=args.message_loss,
        crash_fraction=args.crash_fraction,
        seed=args.seed,
    )


def _cmd_simulate(args: argparse.Namespace) -> None:
    import json

    from halo_vrp.online import simulate

    config = _sim_config(args)
    if args.gif and not args.gif.endswith(".gif"):
        raise HaloError(f"--gif must name a .gif file, got {args.gif}")
    from tqdm import tqdm

    want_trace = args.trace is not None or args.gif is not None
    if args.policy == "oracle":
        from halo_vrp.online.policies.oracle import oracle_result

        result = oracle_result(config, trace=want_trace)
    else:
        # both mission endings are simulated, so the bar counts the steps of both worlds
        with tqdm(desc="simulating", unit="step", delay=2, leave=False) as bar:

            def step(t: float) -> None:
                bar.set_postfix_str(f"t={t:.2f}", refresh=False)
                bar.update()

            result = simulate(
                config, args.policy, trace=want_trace, threads=args.threads, progress=step
            )
    Path(args.json).write_text(json.dumps(result.to_dict(), indent=2) + "\n")
    if args.trace:
        result.write_trace(args.trace)
    if args.gif:
        from halo_vrp.plotting import animate_run

        with tqdm(desc="drawing the GIF", unit="frame", delay=1, leave=False) as bar:

            def frame(k: int, total: int) -> None:
                bar.total = total
                bar.update(k + 1 - bar.n)

            animate_run(result.trace, config, args.gif, progress=frame)
        print(f"wrote {args.gif}")
    print(_run_summary(result, config))
    print(f"wrote {args.json}")


def _run_summary(result, config) -> str:
    """What a simulated run measured, a line each with what the number means."""
    rows = [
        ("completion_time", f"{result.completion_time:.3f}", "the last task done"),
        ("makespan", f"{result.makespan:.3f}",
         "every robot home, sent there by the mission-complete beacon"),
        ("makespan_local", f"{result.makespan_local:.3f}",
         "every robot home by its own rule, with no beacon (it must know the mission over)"),
        ("tasks_completed", f"{result.tasks_completed} of {result.tasks_total}", ""),
        ("messages", f"{result.messages} sent, {result.messages_delivered} delivered",
         f"between robots within tau = {config.comm_radius:g}"),
        ("replan_ms_mean", f"{result.replan_ms_mean:.3f}", "milliseconds per replan, per robot"),
    ]  # fmt: skip
    lines = [f"{key:>16}: {value:<22} {what}".rstrip() for key, value, what in rows]
    if result.messages == 0 and config.num_robots > 1:
        lines.append(
            f"warning: no two robots came within tau = {config.comm_radius:g} of each other: "
            "no message was sent and every robot planned alone"
        )
    return "\n".join(lines)


def _cmd_bench_online(args: argparse.Namespace) -> None:
    from halo_vrp.bench.online import FLEETS, bench_online

    plan = {}
    if args.policies:
        names = tuple(p.strip() for p in args.policies.split(",") if p.strip())
        bad = sorted(set(names) - set(SIM_POLICIES))
        if bad or not names:
            raise HaloError(f"unknown policies {bad}; choose from {', '.join(SIM_POLICIES)}")
        plan["policies"] = names
    if args.fleets:
        try:
            fleets = tuple(
                tuple(int(v) for v in f.lower().split("x")) for f in args.fleets.split(",")
            )
        except ValueError:
            fleets = ((),)
        if any(len(f) != 2 or min(f) < 1 for f in fleets):
            raise HaloError(f"--fleets takes MxN pairs like 10x100,100x1000, got {args.fleets!r}")
        plan["fleets"] = fleets
    else:
        plan["fleets"] = FLEETS
    if args.no_tau:
        plan["taus"] = ()
    if args.no_faults:
        plan["faults"] = ()
    bench_online(
        args.output_dir,
        seeds=args.seeds,
        jobs=args.jobs,
        resume=args.resume,
        command=args.command_line,
        engine=args.engine,
        address=args.address,
        **plan,
    )
    print(f"wrote {Path(args.output_dir) / 'online.md'} and online.csv")


def _unit_float(text: str) -> float:
    value = _nonneg_float(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1), got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from halo_vrp import __version__
    from halo_vrp.generate import DEPOT_MODES, TASK_DISTRIBUTIONS
    from halo_vrp.solve import DEFAULT_METHOD, METHODS

    parser = argparse.ArgumentParser(prog="halo", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"halo-vrp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("solve", help="solve offline min-max instances, write solve JSON")
    p.add_argument("instances", nargs="*", help=".vrp/.tsp/.npz files (none: a generated default)")
    _instance_options(p)
    p.add_argument(
        "--method",
        choices=sorted(METHODS),
        help=f"default: {DEFAULT_METHOD}, or ortools for asymmetric costs",
    )
    p.add_argument(
        "--time-limit",
        type=_positive_float,
        default=1.0,
        metavar="S",
        help="seconds: anytime's whole solve, OR-Tools' and LKH's search (default 1)",
    )
    p.add_argument(
        "--iterations",
        type=_nonneg_int,
        metavar="K",
        help="anytime: K polish steps instead of the clock (the same seed, the same routes)",
    )
    p.add_argument(
        "--turns",
        type=_positive_int,
        metavar="T",
        help="halo: anchor turns decoded, the best kept (default 4, 1 above 20 robots; 1: greedy)",
    )
    p.add_argument(
        "--samples",
        type=_nonneg_int,
        default=0,
        metavar="K",
        help="halo: allocations sampled from each turn besides its argmax (default 0)",
    )
    p.add_argument(
        "--load-rounds",
        type=_nonneg_int,
        metavar="R",
        help="halo: rounds of load feedback before decoding (default 60; 0: the network alone)",
    )
    p.add_argument("--model", default="default", help="halo: default, paper, online or a .pt")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output-dir", required=True)
    p.add_argument(
        "--threads",
        type=_positive_int,
        help="numba and torch threads (default: 1 below 200 tasks, else every core)",
    )
    p.add_argument("--sol", action="store_true", help="also write VRPLIB .sol files")
    p.add_argument("--plot", action="store_true", help="also write a PNG of the routes")
    p.set_defaults(func=_cmd_solve)

    p = sub.add_parser("check", help="check a solve JSON against its instance's own costs")
    p.add_argument("instance", help="the .vrp/.tsp/.npz file that was solved")
    p.add_argument("solution", help="its solve JSON")
    _instance_options(p)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("map", help="make an instance on a map: shortest paths as its costs")
    kinds = p.add_subparsers(dest="map_kind", required=True)
    for kind, text, source in (
        ("grid", "an occupancy grid: shelves and walls as obstacles", "a .png (dark cells are "
         "obstacles) or .npy (non-zero cells are) grid; default: a built-in warehouse floor"),
        ("road", "a road graph", "GraphML with x, y per vertex and length per edge (OSMnx)"),
    ):  # fmt: skip
        m = kinds.add_parser(kind, help=text)
        m.add_argument("map", nargs="?" if kind == "grid" else None, help=source)
        m.add_argument("--tasks", type=_positive_int, required=True)
        m.add_argument("--robots", type=_positive_int, required=True)
        m.add_argument("--service", type=_nonneg_float, default=0.0, help="each task's service")
        m.add_argument("--depot", metavar="X,Y", help="depot position (default: front middle)")
        if kind == "grid":
            m.add_argument("--cell", type=float, default=1.0, help="side of a cell, map units")
        m.add_argument("--seed", type=int, default=0)
        m.add_argument("--output", required=True, help="the instance .npz, with its map")
        m.set_defaults(func=_cmd_map)

    p = sub.add_parser("generate", help="write random instances (.vrp files or an .npz batch)")
    p.add_argument("--tasks", type=_positive_int, required=True)
    p.add_argument("--robots", type=_positive_int, required=True)
    p.add_argument("--depot", choices=DEPOT_MODES, default="centre")
    p.add_argument("--distribution", choices=TASK_DISTRIBUTIONS, default="uniform")
    p.add_argument("--count", type=_positive_int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output", required=True, help="a .vrp/.tsp file, an .npz, or a directory")
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("train", help="train a HALO allocator (REINFORCE + depot curriculum)")
    p.add_argument(
        "--config",
        choices=TRAIN_RECIPES,
        default="default",
        help="the recipe of the shipped weights of that name (its steps, schedule, fleets)",
    )
    p.add_argument("--steps", type=_positive_int)
    p.add_argument("--batch-size", type=_positive_int, help="instances per step")
    p.add_argument("--samples", type=_positive_int, help="allocations sampled per instance")
    p.add_argument("--threads", type=_positive_int, help="torch and numba threads")
    p.add_argument(
        "--baseline",
        choices=TRAIN_BASELINES,
        help="REINFORCE baseline: instance (mean of the instance's samples) or batch",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="a seconds-long run (CI, smoke tests)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    p.add_argument(
        "--device",
        choices=("cpu", "cuda"),
        help="where the network runs (default: cuda when available, else cpu); under torchrun "
        "each rank uses cuda:LOCAL_RANK with nccl, or the CPU with gloo",
    )
    p.add_argument("--output-dir", required=True)
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("simulate", help="one online, decentralised mission")
    _mission_options(p)
    p.add_argument("--json", required=True, help="where the result JSON goes")
    p.add_argument("--trace", help="also write every waypoint and completion (JSON)")
    p.add_argument("--gif", help="also write an animation of the run (.gif)")
    p.add_argument(
        "--threads", type=_positive_int, default=1, help="numba and torch threads (default: 1)"
    )
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("mission", help="one mission with every robot its own process (Zenoh)")
    _mission_options(p)
    p.add_argument("--transport", choices=("zenoh",), default="zenoh")
    p.add_argument(
        "--processes", type=_positive_int, default=10, help="robot processes (default: 10)"
    )
    p.add_argument("--name", default="mission", help="the key expressions' prefix")
    _deadline_option(p)
    p.add_argument("--json", help="where the result JSON goes")
    p.add_argument("--trace", help="also write every waypoint and completion (JSON)")
    p.add_argument(
        "--write-mission", metavar="FILE", help="only write the mission file for halo world/robot"
    )
    p.set_defaults(func=_cmd_mission)

    p = sub.add_parser("router", help="a Zenoh router for the world and robot processes")
    p.add_argument("--listen", default="tcp/127.0.0.1:7447", help="endpoint (default: %(default)s)")
    p.set_defaults(func=_cmd_router)

    p = sub.add_parser("world", help="a mission's world as a process, over Zenoh")
    p.add_argument("--mission", required=True, help="the mission file")
    _deadline_option(p)
    p.add_argument("--connect", required=True, help="Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--json", required=True, help="where the result JSON goes")
    p.add_argument("--trace", help="also write every waypoint and completion (JSON)")
    p.set_defaults(func=_cmd_world)

    p = sub.add_parser("robot", help="some robots of a mission as a process, over Zenoh")
    p.add_argument("--mission", required=True, help="the mission file")
    p.add_argument("--id", type=_robot_ids, dest="ids", help="one robot: I")
    p.add_argument("--ids", type=_robot_ids, help="several robots: A-B")
    p.add_argument("--connect", required=True, help="Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    p.set_defaults(func=_cmd_robot)

    p = sub.add_parser("bench", help="benchmark suites")
    bench = p.add_subparsers(dest="bench_kind", required=True)
    b = bench.add_parser("offline", help="every offline method on the same instances")
    from halo_vrp.bench.suites import SUITES

    b.add_argument("--suite", choices=sorted(SUITES), required=True)
    b.add_argument("--data", default=str(default_benchmarks()), help="folder of the shared sets")
    b.add_argument("--methods", help="comma-separated method rows (default: all of the suite)")
    b.add_argument("--instances", type=_positive_int, help="instances per setting (default: all)")
    b.add_argument("--settings", help='comma-separated settings, e.g. "n=100 m=5" (default: all)')
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--output-dir", default="bench_out")
    b.add_argument(
        "--jobs", type=_positive_int, help="local worker processes (default: runs in this one)"
    )
    _engine_options(b, "<suite>.partial.csv")
    b.set_defaults(func=_cmd_bench)
    b = bench.add_parser("online", help="Table II layout, tau sweep and faults, every policy")
    b.add_argument("--seeds", type=_positive_int, default=20)
    b.add_argument("--policies", help="comma-separated (default: all)")
    b.add_argument("--fleets", help="comma-separated MxN, e.g. 10x100,100x1000 (default: all)")
    b.add_argument("--jobs", type=_positive_int, help="worker processes (default: 2)")
    b.add_argument("--no-tau", action="store_true", help="skip the tau sweep")
    b.add_argument("--no-faults", action="store_true", help="skip the fault report")
    b.add_argument("--output-dir", default="bench_online")
    _engine_options(b, "online.partial.csv")
    b.set_defaults(func=_cmd_bench_online)
    return parser


def _instance_options(p: argparse.ArgumentParser) -> None:
    """How instance files are read, the same for solve and check."""
    p.add_argument("--robots", type=_positive_int, help="fleet size (overrides VEHICLES)")
    p.add_argument(
        "--speeds",
        type=_speeds,
        metavar="V[,V...]",
        help="robot speeds, one for all or one per robot (default: the file's, else 1)",
    )
    p.add_argument(
        "--tsplib-rounding",
        action="store_true",
        help="EUC_2D costs rounded to integers as TSPLIB defines them (default: float)",
    )


def _engine_options(b: argparse.ArgumentParser, partial: str) -> None:
    """``--engine``, ``--address`` and ``--resume``, the same for both benches."""
    b.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="local: worker processes on this machine; ray: one Ray task per run (needs the "
        "cluster extra)",
    )
    b.add_argument(
        "--address",
        help="--engine ray: the cluster's HOST:PORT (from ray start --head) or auto "
        "(default: RAY_ADDRESS, else a private Ray instance on this machine)",
    )
    b.add_argument(
        "--resume", action="store_true", help=f"continue a killed bench from its {partial}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["halo", *argv])  # named in the results files it writes
    try:
        args.func(args)
    except HaloError as exc:
        print(f"halo: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("halo: error: out of memory (try a smaller instance or mission)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("halo: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
