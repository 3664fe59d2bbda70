"""The halo command line: offline solves, online missions (simulated or as processes), benches.

One module per command group (``offline``, ``online``, ``bench``, ``train``), each adding its
parsers; ``args`` holds the argument types and shared options. Library code never prints; this
package does. Every ``HaloError`` becomes one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys

from halo_vrp.cli import bench, offline, online, train
from halo_vrp.cli.args import default_benchmarks
from halo_vrp.cli.train import TRAIN_BASELINES, TRAIN_RECIPES
from halo_vrp.errors import HaloError

__all__ = ["TRAIN_BASELINES", "TRAIN_RECIPES", "build_parser", "default_benchmarks", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The ``halo`` parser, every command group's subcommands under it."""
    from halo_vrp import __version__

    parser = argparse.ArgumentParser(prog="halo", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"halo-vrp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (offline, train, online, bench):
        group.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``halo ARGV`` (default: this process's arguments, as the ``halo`` command does) and
    return its exit status."""
    parser = build_parser()
    own_process = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["halo", *argv])  # named in the results files it writes
    # the process is the command's own (not a caller's, which keeps its kernels as they are)
    args.own_process = own_process
    try:
        code = args.func(args)  # a command that can fail in part returns its status
    except HaloError as exc:
        print(f"halo: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("halo: error: out of memory (try a smaller instance or mission)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("halo: interrupted", file=sys.stderr)
        return 130
    return code or 0
