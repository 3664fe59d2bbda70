"""Instances under their own costs: mTSPLib as an explicit matrix, and a warehouse floor.

Run ``python benchmarks/costs.py [--data DIR] [--seeds S] [--quick]``; it writes
``benchmarks/results/costs/costs.md``. Two tables, each from one process on one thread:

- **mTSPLib, EUC_2D against EXPLICIT FULL_MATRIX**: every instance written as a full matrix of
  its float distances (beside its coordinates) and read back, both forms solved by the same
  method and seed. The polish runs a fixed number of iterations, so that its result depends
  on the seed alone.
- **Warehouse**: ``halo map grid --tasks 200 --robots 10 --seed S`` (the built-in floor, shelves
  as obstacles, costs the shortest paths around them), sweep + polish for 1 s beside OR-Tools
  for 10 s and the constructions, on the same instances.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import tempfile
from pathlib import Path

import numpy as np
from tqdm import tqdm

from halo_vrp import io, solve
from halo_vrp.baselines import polish
from halo_vrp.bench.provenance import header
from halo_vrp.budget import Budget
from halo_vrp.cli import default_benchmarks
from halo_vrp.maps import grid_map, map_instance, warehouse
from halo_vrp.threads import pools

MTSPLIB = ("eil51", "berlin52", "eil76", "rat99")
FLEETS = (2, 3, 5, 7)
POLISH_ITERATIONS = 300
WAREHOUSE_ROWS = (  # (label, method, options)
    ("sweep", "sweep", {}),
    ("halo", "halo", {}),
    ("anytime 1 s", "anytime", {"time_limit": 1.0}),
    ("ortools 10 s", "ortools", {"time_limit": 10.0}),
)


def _mtsplib(data: Path, quick: bool) -> list[str]:
    lines = [
        "| instance | m | sweep EUC_2D | sweep EXPLICIT | halo EUC_2D | halo EXPLICIT "
        f"| +polish {POLISH_ITERATIONS} it. EUC_2D | +polish EXPLICIT |",
        "|---|---|---|---|---|---|---|---|",
    ]
    same = total = 0
    tmp = Path(tempfile.mkdtemp())
    cases = [(name, m) for name in MTSPLIB for m in FLEETS][: 2 if quick else None]
    for name, m in tqdm(cases, desc="mtsplib", unit="case"):
        plain = io.read(data / "mtsplib" / f"{name}.tsp", m)[0]
        io.write_vrplib(tmp / f"{name}.vrp", plain, explicit=True)
        explicit = io.read(tmp / f"{name}.vrp", m)[0]
        cells = []
        for method in ("sweep", "halo"):
            values = [solve(inst, method, seed=0).solution.makespan() for inst in (plain, explicit)]
            cells += [f"{v:.4f}" for v in values]
            same, total = same + (values[0] == values[1]), total + 1
        values = [
            polish(solve(inst, "sweep").solution, Budget.steps(POLISH_ITERATIONS)).makespan()
            for inst in (plain, explicit)
        ]
        cells += [f"{v:.4f}" for v in values]
        same, total = same + (values[0] == values[1]), total + 1
        lines.append(f"| {name} | {m} | " + " | ".join(cells) + " |")
    lines += ["", f"Identical makespans: {same} of {total} pairs."]
    return lines


def _warehouse(seeds: int) -> list[str]:
    base = grid_map(warehouse())
    rows = {label: [] for label, _, _ in WAREHOUSE_ROWS}
    bounds = []
    for seed in tqdm(range(seeds), desc="warehouse", unit="instance"):
        inst, _ = map_instance(base, 200, 10, seed=seed, name=f"warehouse_s{seed}")
        bounds.append(inst.lower_bound())
        for label, method, options in WAREHOUSE_ROWS:
            result = solve(inst, method, seed=seed, **options)
            rows[label].append((result.solution.makespan(), result.runtime_s))
    lines = [
        "| method | " + " | ".join(f"seed {s}" for s in range(seeds)) + " | mean | x LB | time |",
        "|---|" + "---|" * (seeds + 3),
    ]
    for label, values in rows.items():
        spans = np.array([v[0] for v in values])
        times = np.median([v[1] for v in values])
        cells = " | ".join(f"{v:.2f}" for v in spans)
        ratio = np.mean(spans / np.array(bounds))
        lines.append(f"| {label} | {cells} | {spans.mean():.2f} | {ratio:.3f} | {times:.2f}s |")
    cells = " | ".join(f"{b:.2f}" for b in bounds)
    lines.append(f"| lower bound | {cells} | {np.mean(bounds):.2f} | 1.000 | |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=default_benchmarks(), help="shared sets")
    parser.add_argument("--seeds", type=int, default=3, help="warehouse instances")
    parser.add_argument("--quick", action="store_true", help="2 mTSPLib cases, 1 warehouse")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results/costs")
    args = parser.parse_args()
    command = shlex.join(["python", "benchmarks/costs.py", *sys.argv[1:]])
    with pools(1):
        tables = _mtsplib(args.data, args.quick), _warehouse(1 if args.quick else args.seeds)
    text = [
        "# Instances under their own costs",
        "",
        *header(command),
        "",
        "## mTSPLib: EUC_2D and the same distances as an EXPLICIT FULL_MATRIX",
        "",
        *tables[0],
        "",
        "## Warehouse: 200 tasks, 10 robots, one depot, shortest paths around shelves",
        "",
        "Makespans; `x LB`: mean makespan over the lower bound; time: median wall seconds.",
        "",
        *tables[1],
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "costs.md").write_text("\n".join(text) + "\n")
    print("\n".join(text))


if __name__ == "__main__":
    main()
