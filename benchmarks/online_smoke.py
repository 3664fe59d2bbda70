"""Smoke benchmark of the online simulator's non-learned policies.

Run ``python benchmarks/online_smoke.py [--seeds 10] [--policies own-route greedy]``: (10 robots,
100 tasks, tau 0.05, r 0.3, hidden 0 and 0.5) over the seeds, then one (100 robots, 1000 tasks)
own-route run for its replanning time. Prints a markdown table (and writes it to ``--out`` if
given). Single-threaded on purpose: the numbers are per robot.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from halo_vrp.online import SimConfig, get_policy, simulate  # noqa: E402

COLUMNS = (
    "completion_time",
    "makespan",
    "makespan_local",
    "replan_ms_mean",
    "replan_ms_p95",
    "duplicate_arrivals",
    "targets_taken_by_others",
)


def _row(label: str, results: list, wall: float) -> str:
    cells = [f"{np.mean([getattr(r, c) for r in results]):.3f}" for c in COLUMNS]
    done = sum(r.complete for r in results)
    return f"| {label} | {len(results)} | {done} | " + " | ".join(cells) + f" | {wall:.1f} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--policies", nargs="+", default=["own-route", "greedy"])
    ap.add_argument("--big", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    head = "| run | seeds | complete | " + " | ".join(COLUMNS) + " | wall s |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 4)]
    print(head)
    print(lines[1])
    for hidden in (0.0, 0.5):
        for name in args.policies:
            start = time.perf_counter()
            runs = [
                simulate(SimConfig(10, 100, hidden=hidden, seed=s), get_policy(name))
                for s in range(args.seeds)
            ]
            lines.append(_row(f"10x100 h={hidden} {name}", runs, time.perf_counter() - start))
            print(lines[-1], flush=True)
    if args.big:
        start = time.perf_counter()
        big = simulate(SimConfig(100, 1000, seed=0), get_policy("own-route"))
        lines.append(_row("100x1000 h=0 own-route", [big], time.perf_counter() - start))
        print(lines[-1], flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
