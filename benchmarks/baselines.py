"""Quality and speed of the classical baselines: sweep, sweep + polish, OR-Tools.

(a) The shared seed-3333 set, n = 100 (99 tasks, node 0 the depot), m = 5: LKH-3 given 600 s
    per instance averages 2.2058 (GaS paper, Table 1). Target: best classical method <= 2.30 in
    <= 1 s per instance.
(b) The seed paper's protocol: one depot at (0.5, 0.5), 10 robots, 1000 uniform tasks, seeded
    instances. Target: sweep + polish <= 3.0 in <= 2 s per instance (OR-Tools 10 s: about 28).

Usage: python benchmarks/baselines.py [--instances-a 100] [--instances-b 20] [--ortools-a 10]
Prints a markdown table and writes it to benchmarks/results/baselines.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from halo_vrp import Instance, generate
from halo_vrp.baselines import polish, solve_ortools, solve_sweep

ROOT = Path(__file__).resolve().parent
EQT = Path("/work/shared/benchmarks/eqt_seed3333/mtsp100.npz")


def _run(instances, budget_s, ortools_count, ortools_s, seed=0):
    """Rows (method, count, mean makespan, mean lower bound, mean seconds) for one setting."""
    sweep, polished, lower = [], [], []
    for inst in instances:
        tic = time.perf_counter()
        s = solve_sweep(inst, seed=seed)
        t_sweep = time.perf_counter() - tic
        # polish gets what is left of the per-instance budget, less a small margin
        p = polish(s, time_limit_s=max(0.05, budget_s - t_sweep - 0.05), seed=seed)
        t_total = time.perf_counter() - tic
        sweep.append((s.makespan(), t_sweep))
        polished.append((p.makespan(), t_total))
        lower.append(inst.lower_bound())
    rows = [
        ("sweep", sweep, lower),
        (f"sweep + polish (<= {budget_s:g} s in all)", polished, lower),
    ]
    if ortools_count:
        subset = instances[:ortools_count]
        runs = []
        for inst in subset:
            tic = time.perf_counter()
            o = solve_ortools(inst, time_limit_s=ortools_s, seed=seed)
            runs.append((o.makespan(), time.perf_counter() - tic))
        rows.append((f"OR-Tools {ortools_s:g} s", runs, lower[:ortools_count]))
    return [
        (name, len(r), np.mean([x[0] for x in r]), np.mean(lb), np.mean([x[1] for x in r]))
        for name, r, lb in rows
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances-a", type=int, default=100)
    parser.add_argument("--instances-b", type=int, default=20)
    parser.add_argument("--ortools-a", type=int, default=10, help="OR-Tools runs in (a)")
    parser.add_argument("--ortools-b", type=int, default=0, help="OR-Tools (10 s) runs in (b)")
    args = parser.parse_args()

    # compile the numba code outside the timings
    warm = generate(60, 3, seed=12345)
    polish(solve_sweep(warm), time_limit_s=0.05)

    locs = np.load(EQT)["locs"][: args.instances_a]
    set_a = [Instance(x[1:], x[:1], 5, name=f"mtsp100_{i}") for i, x in enumerate(locs)]
    set_b = [generate(1000, 10, seed=s, depot="centre") for s in range(args.instances_b)]
    rows_a = _run(set_a, 1.0, args.ortools_a, 1.0)
    rows_b = _run(set_b, 2.0, args.ortools_b, 10.0)
    table = [
        ("(a) seed 3333, n=100, m=5", "LKH-3 600 s: 2.2058", rows_a),
        ("(b) centre depot, n=1000, m=10", "OR-Tools 10 s: ~28", rows_b),
    ]
    lines = [
        "| setting | method | instances | mean makespan | mean lower bound | s per instance "
        "| reference |",
        "|---|---|---|---|---|---|---|",
    ]
    for setting, ref, rows in table:
        for name, count, ms, lb, sec in rows:
            lines.append(
                f"| {setting} | {name} | {count} | {ms:.4f} | {lb:.4f} | {sec:.3f} | {ref} |"
            )
    text = "\n".join(lines) + "\n"
    print(text)
    out = ROOT / "results" / "baselines.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    header = "# Classical baselines\n\nCommand: `python benchmarks/baselines.py`\n\n"
    out.write_text(header + text)


if __name__ == "__main__":
    main()
