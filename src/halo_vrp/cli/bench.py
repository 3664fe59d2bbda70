"""``halo bench offline`` and ``halo bench online``: the suites, side by side."""

from __future__ import annotations

import argparse
from pathlib import Path

from halo_vrp.cli.args import default_benchmarks, engine_options, output_dir, positive_int
from halo_vrp.errors import HaloError


def add_commands(sub) -> None:
    """The bench command's parsers."""
    from halo_vrp.bench.suites import SUITES

    p = sub.add_parser("bench", help="benchmark suites")
    bench = p.add_subparsers(dest="bench_kind", required=True)
    b = bench.add_parser("offline", help="every offline method on the same instances")
    b.add_argument("--suite", choices=sorted(SUITES), required=True)
    b.add_argument("--data", default=str(default_benchmarks()), help="folder of the shared sets")
    b.add_argument("--methods", help="comma-separated method rows (default: all of the suite)")
    b.add_argument("--instances", type=positive_int, help="instances per setting (default: all)")
    b.add_argument("--settings", help='comma-separated settings, e.g. "n=100 m=5" (default: all)')
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--output-dir", default="bench_out")
    b.add_argument(
        "--jobs", type=positive_int, help="local worker processes (default: runs in this one)"
    )
    engine_options(b, "<suite>.partial.csv")
    b.set_defaults(func=_cmd_bench_offline)
    b = bench.add_parser("online", help="Table II layout, radio sweep and faults, every policy")
    b.add_argument("--seeds", type=positive_int, default=20)
    b.add_argument("--policies", help="comma-separated (default: all but polish-rh)")
    b.add_argument("--fleets", help="comma-separated MxN, e.g. 10x100,100x1000 (default: all)")
    b.add_argument("--jobs", type=positive_int, help="worker processes (default: 2)")
    b.add_argument("--no-radio", action="store_true", help="skip the radio sweep")
    b.add_argument("--no-faults", action="store_true", help="skip the fault report")
    b.add_argument("--output-dir", default="bench_online")
    engine_options(b, "online.partial.csv")
    b.set_defaults(func=_cmd_bench_online)


def _cmd_bench_offline(args: argparse.Namespace) -> None:
    from halo_vrp.bench.offline import run_offline

    run_offline(
        suite=args.suite,
        data_dir=Path(args.data),
        out_dir=output_dir(args.output_dir),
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


def _cmd_bench_online(args: argparse.Namespace) -> None:
    from halo_vrp.bench.online import FLEETS, bench_online
    from halo_vrp.online.policies.registry import NAMES

    plan = {}
    if args.policies:
        names = tuple(p.strip() for p in args.policies.split(",") if p.strip())
        bad = sorted(set(names) - set(NAMES))
        if bad or not names:
            raise HaloError(f"unknown policies {bad}; choose from {', '.join(NAMES)}")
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
    if args.no_radio:
        plan["comm_radii"] = ()
    if args.no_faults:
        plan["faults"] = ()
    bench_online(
        output_dir(args.output_dir),
        seeds=args.seeds,
        jobs=args.jobs,
        resume=args.resume,
        command=args.command_line,
        engine=args.engine,
        address=args.address,
        **plan,
    )
    print(f"wrote {Path(args.output_dir) / 'online.md'} and online.csv")
