"""Ablation of the HALO allocator: each change alone against the paper's configuration.

Every row trains from the same seed for the same number of steps (the same instances, since
they are drawn from ``(seed, step)``), on centre-depot instances with 10 robots and 100 tasks
(no curriculum, to spend the small budget where the test is), then scores the greedy
allocation, routed by the default numba router without polish, on a fixed set of centre-depot
instances (``generate(100, 10, seed=10_000 + i)``). The sweep construction is scored on the
same instances with the same router.

    python benchmarks/ablation.py --steps 600 --out runs/ablation

Results are cached per row in ``OUT/results.json`` (rerunning skips finished rows) and written
to ``benchmarks/results/ablation.md``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from halo_vrp import generate
from halo_vrp.model import load_model
from halo_vrp.policy import greedy_lengths
from halo_vrp.routing.numba_router import NumbaRouter
from halo_vrp.train import TrainConfig, train

INST = {"baseline": "instance", "normalise_advantage": False}
BATCH = {"baseline": "batch", "normalise_advantage": False}
FIX = {"symmetry": "index"}  # the minimal fix: without a breaker the paper policy is uniform


def _paper(desc, train=INST, **arch):
    return desc, dict(model="paper", model_overrides={**FIX, **arch}, **train)


def _default(desc, train=INST, **arch):
    return desc, dict(model="default", model_overrides=arch, **train)


# row name -> (description, TrainConfig keyword arguments)
ROWS = {
    "paper": ("paper network and training (batch-mean baseline)", dict(model="paper", **BATCH)),
    "paper+instance-baseline": (
        "paper network, 8-sample per-instance baseline",
        dict(model="paper", baseline="instance", normalise_advantage=False),
    ),
    "paper+index": _paper("paper + angular index symmetry breaker (base of the rows below)"),
    "paper+index, batch baseline": _paper("... trained with the batch-mean baseline", BATCH),
    "paper+index, adv-norm": _paper(
        "... with advantage normalisation", {"baseline": "instance", "normalise_advantage": True}
    ),
    "paper+mass": _paper("... index -> task-mass quantile breaker", symmetry="mass"),
    "paper+index+relative": _paper("... + per-instance relative features", relative=True),
    "paper+index+gatv2x4": _paper("... + GATv2, 4 heads", attention="gatv2", heads=4),
    "paper+index+rr-attention": _paper(
        "... + attention robot-robot channel", robot_channel="attention"
    ),
    "paper+index+2 layers": _paper("... + 2 layers with FFN", layers=2, ffn=True),
    "paper+index+pair": _paper("... + pairwise compatibility term", pair=True),
    "paper+index+prior": _paper("... + angular prior", prior=3.0),
    "default": _default("the default configuration (all changes)"),
    "default-prior": _default("default without the angular prior", prior=0.0),
    "default-pair": _default("default without the pairwise term", pair=False),
    "default-relative": _default("default without relative features", relative=False),
    "default, mass->index": _default("default with the index breaker", symmetry="index"),
    "default-2 layers": _default("default with one layer", layers=1),
    "default, gat": _default("default with static GAT attention", attention="gat"),
    "default, batch baseline": _default("default, batch-mean baseline (paper training)", BATCH),
    "default, adv-norm": _default(
        "default with advantage normalisation",
        {"baseline": "instance", "normalise_advantage": True},
    ),
    "default, clip 10": _default("default with tanh clipping C = 10 (not 3)", clip=10.0),
    "default+robot-credit": (
        "default with per-robot credit (lambda 0.5)",
        dict(model="default", robot_credit=0.5, **INST),
    ),
}


def test_set(count: int):
    insts = [generate(100, 10, seed=10_000 + i, depot="centre") for i in range(count)]
    tasks = np.stack([i.tasks for i in insts])
    starts = np.stack([i.robot_starts for i in insts])
    ends = np.stack([i.robot_depots for i in insts])
    return insts, tasks, starts, ends


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--instances", type=int, default=100)
    ap.add_argument("--out", type=Path, default=Path("runs/ablation"))
    ap.add_argument("--only", default="", help="row names separated by ';'")
    ap.add_argument("--md", type=Path, default=Path("benchmarks/results/ablation.md"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    cache = args.out / "results.json"
    results = json.loads(cache.read_text()) if cache.is_file() else {}
    insts, tasks, starts, ends = test_set(args.instances)
    router = NumbaRouter()
    if "sweep" not in results:
        try:
            from halo_vrp.baselines.sweep import solve_sweep

            for label, kw in (
                ("sweep", {}),
                ("sweep (1 rotation, 1 pass)", dict(rotations=1, passes=1)),
            ):
                t0 = time.perf_counter()
                ms = [solve_sweep(i, router=router, **kw).makespan() for i in insts]
                results[label] = {
                    "makespan": float(np.mean(ms)),
                    "desc": "baseline",
                    "ms_per_instance": 1000 * (time.perf_counter() - t0) / len(insts),
                }
        except ImportError:
            pass
        results["lower bound"] = {
            "makespan": float(np.mean([i.lower_bound() for i in insts])),
            "desc": "baseline",
        }
    torch.set_num_threads(1)  # numba's OpenMP start resets it
    if "default, untrained" not in results:
        from halo_vrp.model import HaloNet, ModelConfig

        torch.manual_seed(0)
        net = HaloNet(ModelConfig.named("default")).eval()
        ms = greedy_lengths(net, tasks, starts, ends, router).max(1)
        results["default, untrained"] = {
            "makespan": float(ms.mean()),
            "desc": "default at initialisation (the prior alone: nearest mass anchor)",
        }
    only = {s.strip() for s in args.only.split(";") if s.strip()}
    for name, (desc, kw) in ROWS.items():
        if (only and name not in only) or name in results:
            continue
        cfg = TrainConfig(
            steps=args.steps,
            lr=args.lr,
            curriculum=False,
            val_size=32,
            val_every=100,
            ckpt_every=args.steps,
            seed=0,
            **kw,
        )
        t0 = time.perf_counter()
        path = train(cfg, args.out / name.replace(" ", "_").replace(",", "").replace(">", ""))
        wall = time.perf_counter() - t0
        torch.set_num_threads(1)  # numba's OpenMP start resets it
        model = load_model(path)
        ms = greedy_lengths(model, tasks, starts, ends, router).max(1)
        results[name] = {
            "makespan": float(ms.mean()),
            "desc": desc,
            "train_s": wall,
            "steps": args.steps,
            "config": {k: v for k, v in kw.items()},
        }
        cache.write_text(json.dumps(results, indent=2))
        print(f"{name:28s} {ms.mean():.4f}  ({wall:.0f} s)", flush=True)
    cache.write_text(json.dumps(results, indent=2))
    write_md(results, args)


def write_md(results: dict, args) -> None:
    paper = results.get("paper", {}).get("makespan")
    sweep = results.get("sweep", {}).get("makespan")
    lines = [
        "# Ablation: each change alone (HALO allocator)",
        "",
        f"Training: seed 0, {args.steps} steps of 16 instances x 8 samples (batch-mean rows: the",
        "same 128 routed allocations per step), Adam lr "
        f"{args.lr}, centre depot, 10 robots, 100 tasks, 1 CPU thread.",
        f"Test: greedy allocation, numba router, no polish, {args.instances} centre-depot",
        "instances `generate(100, 10, seed=10000 + i)`. Lower is better.",
        "",
        "| row | change | greedy makespan | vs paper | vs sweep | train s |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in results.items():
        ms = r["makespan"]
        vp = f"{ms - paper:+.3f}" if paper and r["desc"] != "baseline" else ""
        vs = f"{ms - sweep:+.3f}" if sweep else ""
        lines.append(
            f"| {name} | {r['desc']} | {ms:.4f} | {vp} | {vs} | {r.get('train_s', 0):.0f} |"
        )
    args.md.parent.mkdir(parents=True, exist_ok=True)
    args.md.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
