"""What each part of the `halo` decode adds: weights, load rounds, anchor turns; beside a sweep.

Run ``python benchmarks/decode.py [--count N] [--quick]``; it writes
``benchmarks/results/decode/decode.{md,csv}``. Every row solves the same generated instances as
the sweep in the same process, one after the other per instance, on one thread; a row's
``x sweep`` is the mean of its makespan over the sweep's, its ``time`` the median of its wall
time over the sweep's on the same instance. ``prior`` is the default architecture at its
initialisation (seed 0): the angular prior and untrained, bounded learned scores, so the
difference to ``default`` is what training adds.
"""

from __future__ import annotations

import argparse
import csv
import shlex
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from halo_vrp import generate, solve
from halo_vrp.bench.provenance import header
from halo_vrp.model import HaloNet, ModelConfig, save_model

SETTINGS = (  # (tasks, robots, depot)
    (100, 5, "uniform"),
    (100, 10, "centre"),
    (100, 10, "per-robot"),
    (1000, 10, "centre"),
)
# (label, weights, turns, load rounds)
ROWS = (
    ("default, greedy, no rounds", "default", 1, 0),
    ("default, greedy", "default", 1, None),
    ("default, 2 turns", "default", 2, None),
    ("default, 4 turns", "default", 4, None),
    ("default, 8 turns", "default", 8, None),
    ("prior, greedy", "prior", 1, None),
    ("prior, 4 turns", "prior", 4, None),
    ("prior, 8 turns", "prior", 8, None),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20, help="instances per setting")
    parser.add_argument("--quick", action="store_true", help="2 instances of the small settings")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results/decode")
    args = parser.parse_args()
    settings = SETTINGS[:2] if args.quick else SETTINGS
    count = 2 if args.quick else args.count
    torch.manual_seed(0)
    prior = Path(tempfile.mkdtemp()) / "prior.pt"
    save_model(HaloNet(ModelConfig.named("default")), prior)
    weights = {"default": "default", "prior": str(prior)}
    records = []
    for n, m, depot in settings:
        label = f"n={n} m={m} depot={depot}"
        for i in tqdm(range(count), desc=label, unit="inst"):
            inst = generate(n, m, seed=10_000 + i, depot=depot)
            base = solve(inst, "sweep", threads=1)
            for row, name, turns, rounds in ROWS:
                sol = solve(
                    inst, "halo", threads=1, model=weights[name], turns=turns, load_rounds=rounds
                )
                records.append(
                    {
                        "setting": label,
                        "instance": i,
                        "row": row,
                        "makespan": sol.makespan(),
                        "runtime_s": sol.runtime_s,
                        "sweep_makespan": base.makespan(),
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
    for row, *_ in ROWS:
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
