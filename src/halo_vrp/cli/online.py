"""``halo simulate``, ``mission``, ``router``, ``world`` and ``robot``: online missions."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from halo_vrp.cli.args import field_flags, positive_float, positive_int, robot_ids
from halo_vrp.errors import HaloError


def add_commands(sub) -> None:
    """The online commands' parsers."""
    p = sub.add_parser("simulate", help="one online, decentralised mission")
    _mission_options(p)
    p.add_argument("--json", required=True, help="where the result JSON goes")
    p.add_argument("--trace", help="also write every waypoint and completion (JSON)")
    p.add_argument("--gif", help="also write an animation of the run (.gif)")
    p.add_argument(
        "--threads", type=positive_int, default=1, help="numba and torch threads (default: 1)"
    )
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("mission", help="one mission with every robot its own process (Zenoh)")
    _mission_options(p)
    p.add_argument("--transport", choices=("zenoh",), default="zenoh")
    p.add_argument(
        "--processes", type=positive_int, default=10, help="robot processes (default: 10)"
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
    p.add_argument("--id", type=robot_ids, dest="ids", help="one robot: I")
    p.add_argument("--ids", type=robot_ids, help="several robots: A-B")
    p.add_argument("--connect", required=True, help="Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    p.set_defaults(func=_cmd_robot)


def _mission_options(p: argparse.ArgumentParser) -> None:
    """The options of one online mission (``SimConfig``'s fields) and its policy."""
    from halo_vrp.online.config import SimConfig
    from halo_vrp.online.policies.registry import DEFAULT_POLICY, NAMES, describe

    p.add_argument("--robots", type=positive_int, required=True)
    p.add_argument("--tasks", type=positive_int, required=True)
    field_flags(p, SimConfig)
    p.add_argument(
        "--policy",
        choices=NAMES,
        default=DEFAULT_POLICY,
        help=f"{describe()} (default: {DEFAULT_POLICY})",
    )


def _deadline_option(p: argparse.ArgumentParser) -> None:
    """The world's pace: lock-step or a tick rate, and how long a robot may stay silent."""
    from halo_vrp.online.runtime import DEADLINE_S

    pace = p.add_mutually_exclusive_group()
    pace.add_argument(
        "--lockstep", action="store_true", help="the world waits for every robot each step"
    )
    pace.add_argument(
        "--hz", type=positive_float, default=10.0,
        help="real time: steps a second; a late robot keeps its last plan (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--deadline", type=positive_float, default=DEADLINE_S,
        help="seconds the world waits for a robot each phase; a robot silent that long is "
        "taken for crashed (default: %(default)s)",
    )  # fmt: skip


def sim_config(args: argparse.Namespace):
    """The ``SimConfig`` of the mission options."""
    from dataclasses import fields

    from halo_vrp.online import SimConfig

    given = {f.name: getattr(args, f.name) for f in fields(SimConfig) if "help" in f.metadata}
    return SimConfig(num_robots=args.robots, num_tasks=args.tasks, **given)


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

    mission = Mission.new(sim_config(args), args.policy, name=args.name)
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


def _cmd_simulate(args: argparse.Namespace) -> None:
    import json

    from halo_vrp.online import simulate

    config = sim_config(args)
    if args.gif and not args.gif.endswith(".gif"):
        raise HaloError(f"--gif must name a .gif file, got {args.gif}")
    from tqdm import tqdm

    want_trace = args.trace is not None or args.gif is not None
    if args.policy == "oracle":
        from halo_vrp.online.oracle import oracle_result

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
         f"between robots within comm_radius = {config.comm_radius:g}"),
        ("replan_ms_mean", f"{result.replan_ms_mean:.3f}", "milliseconds per replan, per robot"),
    ]  # fmt: skip
    lines = [f"{key:>16}: {value:<22} {what}".rstrip() for key, value, what in rows]
    if result.messages == 0 and config.num_robots > 1:
        lines.append(
            f"warning: no two robots came within comm_radius = {config.comm_radius:g} of each "
            "other: no message was sent and every robot planned alone"
        )
    return "\n".join(lines)
