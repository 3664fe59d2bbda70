"""Speed and quality of the single-robot routers on uniform random closed tours.

Run ``python benchmarks/router.py``; it prints a markdown table and writes it to
``benchmarks/results/router/router.md``. Gaps are ``mean(length / reference - 1)``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

import numba
import numpy as np

from halo_vrp.bench.provenance import header
from halo_vrp.routing import ExactRouter, NumbaRouter, ORToolsRouter


def _tours(rng: np.random.Generator, b: int, n: int):
    tasks = rng.random((b, n, 2))
    starts = rng.random((b, 2))
    return starts, starts.copy(), tasks, np.full(b, n)


def _timed(router, batch, repeats: int) -> tuple[float, float]:
    """Median wall seconds and median CPU seconds (all threads) of ``repeats`` calls.

    CPU time is reported too because the machines this runs on are shared: wall time then
    measures the neighbours as much as the router.
    """
    router.route(*batch)
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        router.route(*batch)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=20, help="timed calls per speed row")
    parser.add_argument("--exact-tours", type=int, default=500)
    parser.add_argument("--ortools-tours", type=int, default=12)
    parser.add_argument("--ortools-seconds", type=float, default=1.0)
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results/router/router.md"
    )
    args = parser.parse_args()
    load = os.getloadavg()[0]
    rng = np.random.default_rng(args.seed)
    router = NumbaRouter(seed=args.seed)
    rows = []

    batch = _tours(rng, 5120, 10)
    wall, cpu = _timed(router, batch, args.repeats)
    rows.append(
        ("speed", "5120 tours x 10 tasks", f"{wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU")
    )

    for n in (6, 8, 10, 12):
        batch = _tours(rng, args.exact_tours, n)
        _, exact = ExactRouter().route(*batch)
        _, length = router.route(*batch)
        gap = length / exact - 1
        optimal = np.mean(gap < 1e-9)
        rows.append(
            (
                "gap vs exact",
                f"{args.exact_tours} tours x {n} tasks",
                f"{gap.mean():.3%} mean, {gap.max():.2%} max, {optimal:.1%} optimal",
            )
        )

    batch = _tours(rng, args.ortools_tours, 100)
    reference = ORToolsRouter(time_limit=args.ortools_seconds)
    _, ref = reference.route(*batch)
    _, length = router.route(*batch)
    gap = length / ref - 1
    rows.append(
        (
            f"gap vs OR-Tools GLS {args.ortools_seconds:g} s",
            f"{args.ortools_tours} tours x 100 tasks",
            f"{gap.mean():+.2%} mean, {gap.max():+.2%} max",
        )
    )

    for b, n in ((10, 100), (1, 1000)):
        wall, cpu = _timed(router, _tours(rng, b, n), max(3, args.repeats // 4))
        label = f"{b} tour{'s' if b > 1 else ''} x {n} tasks"
        rows.append(("speed", label, f"{wall * 1e3:.1f} ms wall, {cpu * 1e3:.1f} ms CPU"))

    lines = [
        "# Single-robot routers",
        "",
        *header(shlex.join(["python", "benchmarks/router.py", *sys.argv[1:]])),
        "",
        f"NumbaRouter defaults ({router}), {numba.get_num_threads()} threads, seed {args.seed},",
        f"{os.cpu_count()} CPUs, load average {load:.1f} at the start.",
        "",
        "| measure | problems | result |",
        "|---|---|---|",
        *(f"| {a} | {b} | {c} |" for a, b, c in rows),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
