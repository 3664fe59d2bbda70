"""Simulator speed and solve latency under load: the working tree against an earlier commit.

    python benchmarks/simulator.py [--against b7c55bc] [--fleets 100x1000,300x3000]
        [--policies halo,own-route] [--seeds 3] [--output-dir DIR] [--keep-tree DIR] [--quick]

Checks ``--against`` out into a temporary ``git worktree`` and measures both code trees in one
run, side by side; every measurement is a fresh ``python benchmarks/simulator.py --child``
process with ``PYTHONPATH=<tree>/src``, so it imports that tree's ``halo_vrp``:

- simulator speed: ``simulate(SimConfig(num_robots=M, num_tasks=N, seed=s), policy)`` per
  fleet, policy and seed (300, 301, ...), at one thread (``NUMBA_NUM_THREADS``,
  ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` = 1: one robot's computer): wall seconds of the
  whole call, world steps per second (every ``World.begin_step`` counted, both mission
  endings, the shared prefix once), peak RSS of the process (one process per run, so the peak
  is that run's), replan times and the outcomes (makespans equal, or the trees differ).
  ``policy.warm_up()`` runs once before the clock starts (it loads the weights and the numba
  cache), and an untimed 5x30 run per tree and policy first compiles the numba cache;
- solve latency under load: median ``runtime_s`` of ``solve(generate(100, 10, seed=s),
  "halo")`` for s in 0..19 after one warm-up solve, quiet and then beside a pure-Python busy
  loop (another process, one core), at the library's default threads: the new code picks its
  own thread count, the old one takes numba's default, and that difference is what is measured.

The old tree compiles its numba cache on first use (about a minute for ``halo``): with
``--keep-tree DIR`` the checkout stays in DIR for the next run, which reuses it.

Writes ``simulator.csv`` (one row per tree, fleet, policy and seed) and ``simulator.md`` to
``--output-dir`` and prints the markdown.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import resource
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import mean, median

ROOT = Path(__file__).resolve().parents[1]
THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
FIELDS = ("tree", "commit", "fleet", "policy", "seed", "wall_s", "steps", "steps_per_s")
FIELDS += ("peak_mb", "replan_ms_mean", "replan_ms_p95", "makespan", "makespan_local")
FIELDS += ("completion_time", "tasks_completed", "tasks_total")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def child_sim(spec: dict) -> dict:
    from halo_vrp.online import SimConfig, get_policy, simulate
    from halo_vrp.online.world import World

    steps = 0
    begin = World.begin_step

    def counted(self) -> None:  # World.run is begin_step then end_step, in both trees
        nonlocal steps
        steps += 1
        begin(self)

    World.begin_step = counted
    policy = get_policy(spec["policy"])
    policy.warm_up()
    config = SimConfig(num_robots=spec["robots"], num_tasks=spec["tasks"], seed=spec["seed"])
    start = time.perf_counter()
    r = simulate(config, policy)
    wall = time.perf_counter() - start
    return dict(wall_s=wall, steps=steps, steps_per_s=steps / wall, peak_mb=_peak_mb(),
                replan_ms_mean=r.replan_ms_mean, replan_ms_p95=r.replan_ms_p95,
                makespan=r.makespan, makespan_local=r.makespan_local,
                completion_time=r.completion_time, tasks_completed=r.tasks_completed,
                tasks_total=r.tasks_total)  # fmt: skip


def child_latency(spec: dict) -> dict:
    from halo_vrp.generate import generate
    from halo_vrp.solve import solve

    instances = [generate(100, 10, seed=s) for s in range(spec["instances"])]
    solve(instances[0], "halo")  # warm-up: weights and numba cache
    quiet = median(solve(inst, "halo").runtime_s for inst in instances)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.2)  # let it get going
        loaded = median(solve(inst, "halo").runtime_s for inst in instances)
    finally:
        busy.kill()
        busy.wait()
    return dict(quiet_ms=quiet * 1e3, loaded_ms=loaded * 1e3, ratio=loaded / quiet)


def _child(tree: Path, spec: dict) -> dict:
    """Run one measurement in a fresh process importing ``tree``'s ``halo_vrp``."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    if spec["kind"] == "sim":
        env.update(dict.fromkeys(THREAD_VARS, "1"))
    env["PYTHONPATH"] = str(tree)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", json.dumps(spec)]
    start = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=ROOT)
    print(f"{time.perf_counter() - start:6.1f} s  {tree}  {spec}", file=sys.stderr)
    lines = (done.stderr.strip() or done.stdout.strip() or "no output").splitlines()
    if done.returncode:
        raise RuntimeError(f"{spec} on {tree} failed: {lines[-1]}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    if not out.pop("module").startswith(str(tree)):
        raise RuntimeError(f"{spec}: the child did not import halo_vrp from {tree}")
    return out


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)


def _fleet(text: str) -> tuple[int, int]:
    try:
        m, n = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"fleet {text!r} is not MxN (e.g. 100x1000)") from None
    if m < 1 or n < 1:
        raise argparse.ArgumentTypeError(f"fleet {text!r} needs M, N >= 1")
    return m, n


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _sim_tables(rows: list[dict], fleets, policies) -> list[str]:
    lines = []
    for m, n in fleets:
        lines += [f"## Simulator, {m} robots x {n} tasks", "",
                  "| policy | wall s before | wall s now | now / before | steps/s before | "
                  "steps/s now | peak MB before | peak MB now | replan ms mean/p95 before | "
                  "replan ms mean/p95 now | makespans equal |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for policy in policies:
            by = {t: [r for r in rows if r["tree"] == t and r["fleet"] == f"{m}x{n}"
                      and r["policy"] == policy] for t in ("before", "now")}  # fmt: skip
            wall = {t: mean(r["wall_s"] for r in v) for t, v in by.items()}
            rate = {t: mean(r["steps_per_s"] for r in v) for t, v in by.items()}
            peak = {t: max(r["peak_mb"] for r in v) for t, v in by.items()}
            replan = {
                t: f"{mean(r['replan_ms_mean'] for r in v):.2f} / "
                f"{mean(r['replan_ms_p95'] for r in v):.2f}"
                for t, v in by.items()
            }
            keys = ("makespan", "completion_time", "tasks_completed")
            pairs = zip(by["before"], by["now"], strict=True)
            equal = sum(all(_same(a[k], b[k]) for k in keys) for a, b in pairs)
            seeds = len(by["now"])
            lines.append(
                f"| {policy} | {wall['before']:.2f} | {wall['now']:.2f} | "
                f"{wall['now'] / wall['before']:.2f} | {rate['before']:.0f} | {rate['now']:.0f} | "
                f"{peak['before']:.0f} | {peak['now']:.0f} | {replan['before']} | {replan['now']} "
                f"| {'yes' if equal == seeds else 'no'} ({equal}/{seeds}) |"
            )
        lines.append("")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--against",
        default="b7c55bc",
        help="the commit to compare with (default: b7c55bc, release 0.2.0)",
    )
    parser.add_argument("--fleets", default="100x1000,300x3000", help="MxN,... robots x tasks")
    parser.add_argument("--policies", default="halo,own-route")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 300, 301, ...")
    parser.add_argument("--latency-instances", type=int, default=20)
    parser.add_argument("--output-dir", type=Path, default=ROOT / "benchmarks/results/simulator")
    parser.add_argument("--quick", action="store_true", help="5x30, 1 seed, 3 latency instances")
    parser.add_argument("--keep-tree", type=Path, help="keep (or reuse) the old checkout here")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        import halo_vrp

        spec = json.loads(args.child)
        out = (child_sim if spec["kind"] == "sim" else child_latency)(spec)
        print(json.dumps({**out, "module": halo_vrp.__file__}))
        return 0
    try:
        fleets = [_fleet(f) for f in args.fleets.split(",")]
    except argparse.ArgumentTypeError as e:
        parser.error(str(e))
    policies = [p for p in args.policies.split(",") if p]
    seeds, instances = args.seeds, args.latency_instances
    if args.quick:
        fleets, seeds, instances = [(5, 30)], 1, 3
    if seeds < 1 or instances < 1 or not policies:
        parser.error("--seeds, --latency-instances and --policies need at least one")
    found = _git("rev-parse", "--verify", "--quiet", f"{args.against}^{{commit}}")
    if found.returncode:
        print(f"error: --against {args.against!r} is not a commit of {ROOT}", file=sys.stderr)
        return 1
    full = found.stdout.strip()
    sha = full[:12]
    sys.path.insert(0, str(ROOT / "src"))
    from halo_vrp.bench.provenance import commit, header

    command = shlex.join(["python", "benchmarks/simulator.py", *(argv or sys.argv[1:])])
    lines = ["# Simulator speed and solve latency: before and now", "", *header(command), ""]
    load = os.getloadavg()[0]
    tmp = Path(tempfile.mkdtemp(prefix="simbench_"))
    worktree = args.keep_tree.resolve() if args.keep_tree else tmp / "before"
    there = subprocess.run(["git", "-C", str(worktree), "rev-parse", "HEAD"], capture_output=True)
    reuse = (worktree / ".git").is_file() and there.stdout.decode().strip() == full
    rows, latency = [], {}
    try:
        added = None if reuse else _git("worktree", "add", "--detach", str(worktree), full)
        if added and added.returncode:
            print(f"error: git worktree add failed: {added.stderr.strip()}", file=sys.stderr)
            return 1
        trees = {"before": worktree / "src", "now": ROOT / "src"}
        commits = {"before": sha, "now": commit()}
        for tree in trees.values():  # compiles the numba cache of each tree, untimed
            for policy in policies:
                _child(tree, dict(kind="sim", policy=policy, robots=5, tasks=30, seed=0))
        for m, n in fleets:
            for policy in policies:
                for seed in range(300, 300 + seeds):
                    for name, tree in trees.items():  # interleaved: drift hits both alike
                        spec = dict(kind="sim", policy=policy, robots=m, tasks=n, seed=seed)
                        key = dict(tree=name, commit=commits[name], fleet=f"{m}x{n}")
                        rows.append({**key, "policy": policy, "seed": seed, **_child(tree, spec)})
        for name, tree in trees.items():
            latency[name] = _child(tree, dict(kind="latency", instances=instances))
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    finally:
        if not args.keep_tree:
            _git("worktree", "remove", "--force", str(worktree))
        shutil.rmtree(tmp, ignore_errors=True)
    lines += [f"Before: `{sha}` (`--against {args.against}`); now: the working tree. "
              f"{os.cpu_count()} CPUs, load average {load:.1f} at the start. Simulator runs at "
              f"one thread, seeds 300..{299 + seeds}; means over the seeds (peak: the largest); "
              "one process per run.", ""]  # fmt: skip
    lines += _sim_tables(rows, fleets, policies)
    lines += [f"## Latency: `solve(generate(100, 10, seed=s), \"halo\")`, s < {instances}", "",
              "Median `runtime_s`, default threads, quiet and beside a busy-loop process.", "",
              "| code | quiet ms | loaded ms | loaded / quiet |", "|---|---|---|---|"]  # fmt: skip
    for name, v in latency.items():
        lines.append(f"| {name} | {v['quiet_ms']:.1f} | {v['loaded_ms']:.1f} | {v['ratio']:.2f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "simulator.md").write_text(text)
    with (args.output_dir / "simulator.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
