"""Render the markdown of ``halo bench online`` from its CSV, whole or partial.

    python benchmarks/online_table.py DIR/online.partial.csv [--out DIR/online.md]

A bench that was stopped keeps its finished runs in ``online.partial.csv``; this turns them
(or a finished ``online.csv``) into the same tables, with the seeds each cell really has.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from halo_vrp.bench.online import markdown

INTS = ("robots", "tasks", "seed", "tasks_completed", "messages", "duplicate_arrivals")
FLOATS = ("hidden", "tau", "wall_s", "replan_ms_mean", "replan_ms_p95")
TIMES = ("completion_time", "makespan", "makespan_local")


def read_rows(path: Path) -> list[dict]:
    rows = []
    with path.open() as f:
        for r in csv.DictReader(f):
            for k in INTS + ("targets_taken_by_others",):
                r[k] = int(r[k])
            for k in FLOATS:
                r[k] = float(r[k])
            for k in TIMES:
                r[k] = float(r[k]) if r[k] else None
            r["complete"] = r["complete"] == "True"
            rows.append(r)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", type=Path)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    rows = read_rows(args.csv)
    text = markdown(rows, wall=sum(r["wall_s"] for r in rows) / 2, jobs=2)
    text = text.replace(" min wall on 2 worker", " min of run time (sum / 2) on 2 worker")
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
