"""What the network adds online: the same policy with the network's prior, with its learned part
zeroed, and with the sweep's prior, beside the central references, on the same scenarios.

Run ``python benchmarks/online_ablation.py [--seeds 20] [--large-seeds 5] [--jobs 2] [--quick]``;
it writes ``benchmarks/results/online_ablation/ablation.{md,csv}``. Rows, every one on the
scenarios of the same seeds (``comm_radius`` 0.05, ``obs_radius`` 0.3; 10 robots and 100 tasks
at hidden 0 and 0.5, 100 robots and 1,000 tasks at hidden 0, where the central ``polish-rh`` is
left out: it takes minutes a run there):

- ``halo``: the roster prior built by the shipped ``default`` network (greedy, then the prior's
  fixed polish), joint plans among robots that know alike;
- ``halo, zeroed``: the same with the network's learned scores zeroed (its query projection and
  pair term set to 0), so that its angular prior alone builds the roster prior;
- ``roster``: the same with the sweep building the prior (no network anywhere);
- ``polish-rh`` and ``oracle``: the central references.

Cells are mean ``completion_time / makespan``; ``x polish-rh`` divides each by the reference's.
"""

from __future__ import annotations

import argparse
import csv
import shlex
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from halo_vrp.allocator.model import load_network, save_model, zeroed
from halo_vrp.bench.provenance import header

ROWS = ("halo", "halo, zeroed", "roster", "polish-rh", "oracle")


def zeroed_weights(path: Path) -> Path:
    """The shipped default network with its learned compatibility zeroed, saved to ``path``."""
    return save_model(zeroed(load_network("default")), path)


def _run(job: tuple) -> dict:
    row, (m, n, hidden), seed, zeroed = job
    from halo_vrp.online import Roster, SimConfig, simulate
    from halo_vrp.online.oracle import oracle_result

    cfg = SimConfig(m, n, hidden=hidden, seed=seed)
    if row == "oracle":
        result = oracle_result(cfg)
    else:
        policy = {"halo": "halo", "roster": "roster", "polish-rh": "polish-rh"}.get(row)
        result = simulate(cfg, policy or Roster(prior=str(zeroed)))
    assert result.tasks_completed == cfg.num_tasks, (row, hidden, seed)
    return {
        "row": row,
        "robots": m,
        "tasks": n,
        "hidden": hidden,
        "seed": seed,
        "completion_time": result.completion_time,
        "makespan": result.makespan,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds at 10 robots")
    parser.add_argument("--large-seeds", type=int, default=5, help="seeds at 100 robots")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--quick", action="store_true", help="2 seeds")
    out = Path(__file__).parent / "results/online_ablation"
    parser.add_argument("--out", type=Path, default=out)
    args = parser.parse_args()
    seeds = 2 if args.quick else args.seeds
    large = 0 if args.quick else args.large_seeds
    command = shlex.join(["python", "benchmarks/online_ablation.py", *sys.argv[1:]])
    zeroed = zeroed_weights(Path(tempfile.mkdtemp()) / "zeroed.pt")
    cells = [((10, 100, 0.0), seeds), ((10, 100, 0.5), seeds), ((100, 1000, 0.0), large)]
    cells = [(cell, k) for cell, k in cells if k > 0]
    jobs = [
        (r, cell, s, zeroed)
        for cell, k in cells
        for s in range(k)
        for r in ROWS
        if not (r == "polish-rh" and cell[0] > 10)
    ]
    jobs.sort(key=lambda job: -job[1][1])  # the long runs first, so the workers end together
    with ProcessPoolExecutor(args.jobs) as pool:
        records = list(tqdm(pool.map(_run, jobs), total=len(jobs), desc="runs", unit="run"))
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "ablation.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    lines = [
        "# What the network adds online",
        "",
        *header(command),
        "",
        "`comm_radius` 0.05, `obs_radius` 0.3. Cells: mean completion time / makespan; then each"
        " over `polish-rh`'s, or at 100 robots over the oracle's.",
        "",
        "| robots | tasks | hidden | seeds | " + " | ".join(ROWS) + " |",
        "|---|---|---|---|" + "---|" * len(ROWS),
    ]
    for (m, n, h), k in cells:
        here = [x for x in records if (x["robots"], x["tasks"], x["hidden"]) == (m, n, h)]
        mean = {}
        for r in ROWS:
            mine = [x for x in here if x["row"] == r]
            if mine:
                mean[r] = [
                    np.mean([x[key] for x in mine]) for key in ("completion_time", "makespan")
                ]
        ref = mean.get("polish-rh", mean["oracle"])
        cells_md = [
            f"{c:.3f} / {s:.3f} ({c / ref[0]:.3f}x / {s / ref[1]:.3f}x)" if r in mean else "-"
            for r in ROWS
            for c, s in [mean.get(r, (0.0, 0.0))]
        ]
        lines.append(f"| {m} | {n} | {h:g} | {k} | " + " | ".join(cells_md) + " |")
    (args.out / "ablation.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
