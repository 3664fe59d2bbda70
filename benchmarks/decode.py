"""What each part of the `halo` decode adds: weights, load rounds, anchor turns; beside a sweep,
alone and polished as ``anytime`` polishes it.

Run ``python benchmarks/decode.py [--count N] [--quick]``; it writes
``benchmarks/results/decode/decode.{md,csv}``. Every row solves the same generated instances as
the sweep in the same process, one after the other per instance, on one thread; a row's
``x sweep`` is the mean of its makespan over the sweep's, its ``time`` the median of its wall
time over the sweep's on the same instance. Weights: ``default`` ships; ``zeroed`` is it with
its learned compatibility zeroed (``halo_vrp.allocator.model.zeroed``: the angular prior alone);
``prior`` is the default architecture at its initialisation (seed 0); both run in torch, the
shipped network in its ONNX export, so their times are longer. ``+ polish`` rows polish the
start for ``POLISH_STEPS`` steps, as ``anytime`` polishes its start, beside the sweep's first
pass polished the same way: what the network adds to the default solve.
"""

from __future__ import annotations

import argparse
import csv
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from halo_vrp import generate, solve
from halo_vrp.allocator.model import HaloNet, ModelConfig, load_network, save_model, zeroed
from halo_vrp.baselines import polish, solve_sweep
from halo_vrp.bench.provenance import header
from halo_vrp.budget import Budget
from halo_vrp.options import SolveOptions
from halo_vrp.solve import warm_up

SETTINGS = (  # (tasks, robots, depot)
    (100, 2, "uniform"),
    (100, 5, "uniform"),
    (100, 10, "centre"),
    (100, 10, "per-robot"),
    (1000, 10, "centre"),
)
POLISH_STEPS = 40  # with the start, about the sweep's own time at 100 tasks
# (label, weights, turns, load rounds, polished); weights "sweep-1pass": the sweep's first pass
ROWS = (
    ("default, greedy, no rounds", "default", 1, 0, False),
    ("default, greedy", "default", 1, None, False),
    ("default, 2 turns", "default", 2, None, False),
    ("default, 4 turns", "default", 4, None, False),
    ("default, 8 turns", "default", 8, None, False),
    ("zeroed, greedy", "zeroed", 1, None, False),
    ("zeroed, 4 turns", "zeroed", 4, None, False),
    ("prior, greedy", "prior", 1, None, False),
    ("prior, 4 turns", "prior", 4, None, False),
    ("prior, 8 turns", "prior", 8, None, False),
    ("default, 4 turns + polish", "default", 4, None, True),
    ("zeroed, 4 turns + polish", "zeroed", 4, None, True),
    ("prior, 4 turns + polish", "prior", 4, None, True),
    ("sweep's first pass + polish", "sweep-1pass", None, None, True),
)


def _row(inst, weights: str, turns, rounds, polished: bool) -> tuple:
    """One row's solution on ``inst`` and its seconds, the start's and the polish's."""
    tic = time.perf_counter()
    if weights == "sweep-1pass":
        sol = solve_sweep(inst, rotations=1, passes=1)
    else:
        options = dict(threads=1, model=weights, turns=turns, load_rounds=rounds)
        sol = solve(inst, "halo", **options).solution
    if polished:  # by steps: the checkpoints run torch, slower than the shipped export
        sol = polish(sol, Budget.steps(POLISH_STEPS))
    return sol, time.perf_counter() - tic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20, help="instances per setting")
    parser.add_argument("--quick", action="store_true", help="2 instances of the small settings")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results/decode")
    args = parser.parse_args()
    settings = SETTINGS[:2] if args.quick else SETTINGS
    count = 2 if args.quick else args.count
    torch.manual_seed(0)
    folder = Path(tempfile.mkdtemp())
    prior = save_model(HaloNet(ModelConfig.named("default")), folder / "prior.pt")
    zero = save_model(zeroed(load_network("default")), folder / "zeroed.pt")
    weights = {"default": "default", "prior": str(prior), "zeroed": str(zero)}
    weights["sweep-1pass"] = "sweep-1pass"
    records = []
    for n, m, depot in settings:
        label = f"n={n} m={m} depot={depot}"
        for i in tqdm(range(count), desc=label, unit="inst"):
            inst = generate(n, m, seed=10_000 + i, depot=depot)
            if i == 0:  # every row's kernels and weights loaded before any clock
                warm_up(inst, "anytime", SolveOptions(threads=1))
                for _, name, turns, rounds, polished in ROWS:
                    _row(inst, weights[name], turns, rounds, polished)
            base = solve(inst, "sweep", threads=1)
            for row, name, turns, rounds, polished in ROWS:
                sol, seconds = _row(inst, weights[name], turns, rounds, polished)
                records.append(
                    {
                        "setting": label,
                        "instance": i,
                        "row": row,
                        "makespan": sol.makespan(),
                        "runtime_s": seconds,
                        "sweep_makespan": base.solution.makespan(),
                        "sweep_runtime_s": base.runtime_s,
                    }
                )
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "decode.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    labels = [f"n={n} m={m} depot={d}" for n, m, d in settings]
    lines = [
        "# What the halo decode's parts add",
        "",
        *header(shlex.join(["python", "benchmarks/decode.py", *sys.argv[1:]])),
        "",
        f"{count} generated instances per setting, one thread. Each cell: mean makespan over the",
        "sweep's on the same instance, and (in brackets) median wall time over the sweep's.",
        "",
        "| row | " + " | ".join(labels) + " |",
        "|---|" + "---|" * len(labels),
    ]
    first_polished = next(row for row, *_, polished in ROWS if polished)
    for row, *_ in ROWS:
        if row == first_polished:
            lines.append(f"| *then {POLISH_STEPS} polish steps* |" + " |" * len(labels))
        cells = []
        for label in labels:
            mine = [r for r in records if r["row"] == row and r["setting"] == label]
            ratio = np.mean([r["makespan"] / r["sweep_makespan"] for r in mine])
            time = np.median([r["runtime_s"] / r["sweep_runtime_s"] for r in mine])
            cells.append(f"{ratio:.4f} ({time:.2f})")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    (args.out / "decode.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
