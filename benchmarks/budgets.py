"""Budgets kept: offline solves through the command line under ``--time-limit``, counted against
the bench's bound (``halo_vrp.bench.offline.over_budget``: 1.2 x budget + 5 ms).

Run ``python benchmarks/budgets.py [--data DIR] [--count 100] [--budgets 0.015,0.1,1]``; it writes
``benchmarks/results/budgets/budgets.{md,csv}``. Every run is a ``halo solve`` process, its time
the ``runtime_s`` of the solve JSON it writes. Parts, each at every budget:

- ``batch``: the seed-3333 set at n=100, m in 2, 3, 5, 10, each ``m`` one call over its instances;
- ``single``: the same set's first 20 instances at m=5, one call a file;
- ``minmax``: each file of the min-max sets with each of its fleet sizes, one call a file;
- ``multi-depot``: 20 generated instances of 100 tasks and 5 robots at their own depots, one call a
  file and one call over all: the single calls must polish as the batch does (same makespans);
- ``ortools``: the seed-3333 first 20 at m=5 by OR-Tools, at 0.1 s and 1 s.
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from halo_vrp import generate, io
from halo_vrp.bench.offline import over_budget
from halo_vrp.bench.provenance import header
from halo_vrp.bench.suites import MINMAX_BEST
from halo_vrp.cli import default_benchmarks

HALO = [sys.executable, "-m", "halo_vrp"]
SEED3333_ROBOTS = (2, 3, 5, 10)


def _solve(files: list[Path], out: Path, *args: str) -> list[dict]:
    """``halo solve FILES ARGS`` in a fresh folder: the solve JSONs it wrote."""
    out.mkdir(parents=True)
    cmd = [*HALO, "solve", *map(str, files), *args, "--output-dir", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{shlex.join(cmd)} failed:\n{done.stderr}")
    return [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]


def _rows(part: str, budget: float, results: list[dict], method: str = "anytime") -> list[dict]:
    return [
        {
            "part": part,
            "method": method,
            "budget_s": budget,
            "instance": r["instance"],
            "made_by": r["method"],
            "makespan": r["makespan"],
            "runtime_s": r["runtime_s"],
            "over": over_budget(r["runtime_s"], budget),
        }
        for r in results
    ]


def run(data: Path, count: int, budgets: list[float], tmp: Path) -> list[dict]:
    locs = np.load(data / "eqt_seed3333" / "mtsp100.npz")["locs"][:count]
    batch = tmp / "seed3333.npz"
    np.savez(batch, locs=locs)
    singles = []
    for i, inst in enumerate(io.read(batch, 5)[:20]):
        singles.append(tmp / f"s{i}.vrp")
        io.write_vrplib(singles[-1], inst)
    multi = []
    for i in range(20):
        multi.append(tmp / f"md{i}.vrp")
        io.write_vrplib(multi[-1], generate(100, 5, seed=70_000 + i, depot="per-robot"))
    rows, k = [], 0

    def out() -> Path:
        nonlocal k
        k += 1
        return tmp / f"out{k}"

    for b in budgets:
        limit = ["--time-limit", str(b)]
        for m in SEED3333_ROBOTS:
            rows += _rows("batch", b, _solve([batch], out(), "--robots", str(m), *limit))
        for f in singles:
            rows += _rows("single", b, _solve([f], out(), *limit))
        for name, best in MINMAX_BEST.items():
            for m in best:
                path = data / "minmax_sets" / f"{name}.tsp"
                rows += _rows("minmax", b, _solve([path], out(), "--robots", str(m), *limit))
        for f in multi:
            rows += _rows("multi-depot", b, _solve([f], out(), *limit))
        rows += _rows("multi-depot batch", b, _solve(multi, out(), *limit))
    for b in (0.1, 1.0):
        ortools = ["--method", "ortools", "--time-limit", str(b)]
        rows += _rows("ortools", b, _solve(singles, out(), *ortools), "ortools")
    return rows


def markdown(rows: list[dict], command: str) -> str:
    lines = [
        "# Budgets kept by `halo solve`",
        "",
        *header(command),
        "",
        "Runs past 1.2 x budget + 5 ms (`runtime_s`, each run a `halo solve` process), per part",
        "and budget; the worst run's time over its budget.",
        "",
        "| part | method | budget s | runs | past the bound | worst / budget |",
        "|---|---|---|---|---|---|",
    ]
    keys = sorted({(r["part"], r["method"], r["budget_s"]) for r in rows}, key=str)
    for part, method, b in keys:
        mine = [r for r in rows if (r["part"], r["method"], r["budget_s"]) == (part, method, b)]
        worst = max(r["runtime_s"] for r in mine) / b
        over = sum(r["over"] for r in mine)
        lines.append(f"| {part} | {method} | {b:g} | {len(mine)} | {over} | {worst:.2f} |")
    lines += ["", "Per budget, every anytime run together:", ""]
    lines += ["| budget s | runs | past the bound |", "|---|---|---|"]
    for b in sorted({r["budget_s"] for r in rows if r["method"] == "anytime"}):
        mine = [r for r in rows if r["method"] == "anytime" and r["budget_s"] == b]
        lines.append(f"| {b:g} | {len(mine)} | {sum(r['over'] for r in mine)} |")
    single = {(r["budget_s"], r["instance"]): r for r in rows if r["part"] == "multi-depot"}
    batch = {(r["budget_s"], r["instance"]): r for r in rows if r["part"] == "multi-depot batch"}
    same = sum(single[k]["makespan"] == batch[k]["makespan"] for k in single if k in batch)
    polished = sum(r["made_by"].endswith("+polish") for r in single.values())
    lines += [
        "",
        f"Multi-depot, one call a file against one call over all: {polished} of {len(single)} "
        f"single calls polished; {same} of {len(single)} makespans equal to the batch's.",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=default_benchmarks())
    parser.add_argument("--count", type=int, default=100, help="seed-3333 instances per m")
    parser.add_argument("--budgets", default="0.015,0.1,1")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results/budgets")
    args = parser.parse_args()
    budgets = [float(b) for b in args.budgets.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        rows = run(args.data, args.count, budgets, Path(tmp))
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "budgets.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    command = shlex.join(["python", "benchmarks/budgets.py", *sys.argv[1:]])
    (args.out / "budgets.md").write_text(markdown(rows, command))
    print(f"wrote {args.out / 'budgets.md'}")


if __name__ == "__main__":
    main()
