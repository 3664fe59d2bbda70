"""What the network adds online: the same policy with the network's prior, with its learned part
zeroed, and with the sweep's prior, beside the central references, on the same scenarios.

Run ``python benchmarks/online_ablation.py [--seeds 20] [--jobs 2] [--quick]``; it writes
``benchmarks/results/online_ablation/ablation.{md,csv}``. Rows, every one on the scenarios of
the same seeds (10 robots, 100 tasks, ``tau`` 0.05, ``r`` 0.3):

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
import torch
from tqdm import tqdm

from halo_vrp.bench.provenance import header
from halo_vrp.model import halo_model, save_model

HIDDEN = (0.0, 0.5)
ROWS = ("halo", "halo, zeroed", "roster", "polish-rh", "oracle")


def zeroed_weights(path: Path) -> Path:
    """The shipped default network with its learned compatibility zeroed, saved to ``path``."""
    model = halo_model("default")
    zeroed = type(model)(model.config)
    zeroed.load_state_dict(model.state_dict())
    with torch.no_grad():
        zeroed.w_q.weight.zero_()  # no query, no learned compatibility
        if zeroed.pair is not None:
            zeroed.pair[-1].weight.zero_()
            zeroed.pair[-1].bias.zero_()
    return save_model(zeroed, path)


def _run(job: tuple) -> dict:
    row, hidden, seed, zeroed = job
    from halo_vrp.online import HaloOnline, SimConfig, simulate
    from halo_vrp.online.oracle import oracle_result

    cfg = SimConfig(10, 100, hidden=hidden, seed=seed)
    if row == "oracle":
        result = oracle_result(cfg)
    else:
        policy = {"halo": "halo", "roster": "roster", "polish-rh": "polish-rh"}.get(row)
        result = simulate(cfg, policy or HaloOnline(prior=str(zeroed)))
    assert result.tasks_completed == cfg.num_tasks, (row, hidden, seed)
    return {
        "row": row,
        "hidden": hidden,
        "seed": seed,
        "completion_time": result.completion_time,
        "makespan": result.makespan,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--jobs", type=int, default=2, help="worker processes")
    parser.add_argument("--quick", action="store_true", help="2 seeds")
    out = Path(__file__).parent / "results/online_ablation"
    parser.add_argument("--out", type=Path, default=out)
    args = parser.parse_args()
    seeds = 2 if args.quick else args.seeds
    command = shlex.join(["python", "benchmarks/online_ablation.py", *sys.argv[1:]])
    zeroed = zeroed_weights(Path(tempfile.mkdtemp()) / "zeroed.pt")
    jobs = [(r, h, s, zeroed) for h in HIDDEN for s in range(seeds) for r in ROWS]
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
        f"10 robots, 100 tasks, `tau` 0.05, `r` 0.3, {seeds} seeds. Cells: mean completion time"
        " / makespan, then each over `polish-rh`'s.",
        "",
        "| hidden | " + " | ".join(ROWS) + " |",
        "|---|" + "---|" * len(ROWS),
    ]
    for h in HIDDEN:
        mean = {
            r: [np.mean([x[k] for x in records if x["row"] == r and x["hidden"] == h])
                for k in ("completion_time", "makespan")]
            for r in ROWS
        }  # fmt: skip
        ref = mean["polish-rh"]
        cells = [
            f"{c:.3f} / {m:.3f} ({c / ref[0]:.3f}x / {m / ref[1]:.3f}x)" for c, m in mean.values()
        ]
        lines.append(f"| {h:g} | " + " | ".join(cells) + " |")
    (args.out / "ablation.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
