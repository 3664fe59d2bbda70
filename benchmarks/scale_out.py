"""Scale-out on this machine: data-parallel training and the benches on a Ray cluster.

    python benchmarks/scale_out.py [--steps 300] [--big-steps 100] [--seeds 5] [--data DIR]

Measures, on the machine it runs on:

- ``torchrun --nproc-per-node 1`` and ``2`` training the default recipe for ``--steps`` steps
  (the same command line but for the process count): instances per second and the two
  validation curves side by side; the same with 64 instances a step for ``--big-steps``;
- a 2-process ``--quick`` run killed (SIGKILL) after its checkpoint at step >= 50 and resumed,
  against the same run unbroken: final validation and weights;
- ``halo bench online`` on the (10, 100) Table II cell with ``--seeds`` seeds, on the local
  pool (2 processes) and on a two-raylet Ray cluster of one CPU each on loopback, once more
  with a Ray worker killed mid-bench: rows compared, wall times, Ray's cost per task;
- ``halo bench offline --suite seed3333 --methods sweep`` in this process and on Ray.

Writes ``benchmarks/results/scale_out/scale_out.md``; the runs' own files go to a temporary
folder. Stops every Ray process on the machine at the end (``ray stop --force``).
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "scale_out"
HALO = [sys.executable, "-m", "halo_vrp"]
TORCHRUN = [sys.executable, "-m", "torch.distributed.run", "--standalone"]
# Ray replaces 127.0.0.1 by the machine's outward address; 127.0.0.2 is loopback and kept
LOOPBACK, PORT = "127.0.0.2", 6391
ADDRESS = f"{LOOPBACK}:{PORT}"
POLICIES = "halo,roster,halo-local,own-route,greedy,cbba,oracle"
# the oracle polishes for a second: its rows depend on the core's speed, on any engine
TIMED = ("oracle",)
TIMING = ("wall_s", "runtime_s", "replan_ms_mean", "replan_ms_p95")


def _run(cmd: list[str], **kw) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)
    return time.perf_counter() - start


def _busy() -> str:
    """Other processes' load on the machine, read before a part starts (nothing of ours runs):
    the measurements mean something only on idle cores."""
    return f"load average before this part: {os.getloadavg()[0]:.2f} (1 min)"


class Others:
    """CPU seconds the machine spent outside this script's own child processes while the
    block ran (from ``/proc/stat`` less ``RUSAGE_CHILDREN``): other work on the cores, which
    the timings of the block then share them with. Ray's daemons count as others."""

    @staticmethod
    def _now() -> tuple[float, float]:
        fields = Path("/proc/stat").read_text().split("\n")[0].split()[1:]
        busy = sum(int(v) for i, v in enumerate(fields) if i not in (3, 4))  # not idle, iowait
        own = resource.getrusage(resource.RUSAGE_CHILDREN)
        return busy / os.sysconf("SC_CLK_TCK"), own.ru_utime + own.ru_stime

    def __enter__(self) -> Others:
        self._start = self._now()
        return self

    def __exit__(self, *exc) -> None:
        (b0, o0), (b1, o1) = self._start, self._now()
        self.seconds = max(0.0, (b1 - b0) - (o1 - o0))


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _measures(path: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in _rows(path)]


def _same_weights(a: Path, b: Path) -> bool:
    import torch

    sa = torch.load(a, map_location="cpu", weights_only=True)["state_dict"]
    sb = torch.load(b, map_location="cpu", weights_only=True)["state_dict"]
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def _train(tmp: Path, procs: int, extra: list[str]) -> tuple[float, list[dict]]:
    out = tmp / f"train_{procs}_{'_'.join(extra)}"
    cmd = [*TORCHRUN, "--nproc-per-node", str(procs), "-m", "halo_vrp", "train"]
    wall = _run([*cmd, "--config", "default", *extra, "--output-dir", str(out)])
    return wall, _rows(out / "log.csv")


def ddp_throughput(tmp: Path, steps: int, big_steps: int) -> list[str]:
    busy = _busy()
    setups = {
        f"--steps {steps}": ["--steps", str(steps)],
        f"--steps {big_steps} --batch-size 64": ["--steps", str(big_steps), "--batch-size", "64"],
    }
    runs, others = {}, {}
    for name, extra in setups.items():
        for p in (1, 2):
            with Others() as other:
                runs[(name, p)] = _train(tmp, p, extra)
            others[(name, p)] = other.seconds
    lines = [
        "## Data-parallel training: `torchrun --nproc-per-node P`, P = 1 and 2",
        "",
        "`torchrun --standalone --nproc-per-node P -m halo_vrp train --config default OPTIONS "
        "--output-dir DIR`: the default recipe (100 tasks, 10 or 5 robots, 8 samples per "
        "instance, 16 instances a step unless `--batch-size`; one torch/numba thread per "
        "process). With 2 processes each draws half of the step's instances; rank 0 also "
        "validates (2 x 64 instances every 100 steps) while rank 1 waits at the next gradient "
        f"exchange; {busy}.",
        "",
        "| OPTIONS | processes | instances / s (log.csv: training + validation) | command "
        "wall s (with start-up) | speed-up | CPU s of other processes meanwhile |",
        "|---|---|---|---|---|---|",
    ]
    for name in setups:
        base = float(runs[(name, 1)][1][-1]["instances_per_s"])
        for p in (1, 2):
            wall, log = runs[(name, p)]
            rate = float(log[-1]["instances_per_s"])
            lines.append(
                f"| `{name}` | {p} | {rate:.1f} | {wall:.1f} | {rate / base:.2f} | "
                f"{others[(name, p)]:.1f} |"
            )
    one, two = runs[(f"--steps {steps}", 1)][1], runs[(f"--steps {steps}", 2)][1]
    lines += [
        "",
        f"Curves of the `--steps {steps}` runs (the two draw other instances, so they differ a "
        "little):",
        "",
        "| step | train makespan, 1 / 2 | val centre, 1 / 2 | val multi, 1 / 2 |",
        "|---|---|---|---|",
    ]
    for a, b in zip(one, two, strict=True):
        lines.append(
            f"| {a['step']} | {float(a['train_makespan']):.4f} / {float(b['train_makespan']):.4f}"
            f" | {float(a['val_centre']):.4f} / {float(b['val_centre']):.4f}"
            f" | {float(a['val_multi']):.4f} / {float(b['val_multi']):.4f} |"
        )
    return lines


def ddp_resume(tmp: Path, kill_at: int = 50) -> list[str]:
    import torch

    base = [*TORCHRUN, "--nproc-per-node", "2", "-m", "halo_vrp", "train", "--quick"]
    base += ["--steps", "100", "--batch-size", "8"]
    full, killed = tmp / "resume_full", tmp / "resume_killed"
    _run([*base, "--output-dir", str(full)])
    proc = subprocess.Popen(
        [*base, "--output-dir", str(killed)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own process group: the kill takes torchrun and its ranks
    )
    ckpt = killed / "checkpoint.pt"
    while proc.poll() is None:
        try:
            step = torch.load(ckpt, map_location="cpu", weights_only=False)["step"]
        except (OSError, RuntimeError, EOFError, KeyError):
            step = 0
        if step >= kill_at:
            os.killpg(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait()
    at = torch.load(ckpt, map_location="cpu", weights_only=False)["step"]
    _run([*base, "--output-dir", str(killed), "--resume"])
    a, b = _rows(full / "log.csv")[-1], _rows(killed / "log.csv")[-1]
    same = _same_weights(full / "final.pt", killed / "final.pt")
    return [
        "## Resume under DDP after a kill",
        "",
        "`torchrun --standalone --nproc-per-node 2 -m halo_vrp train --quick --steps 100 "
        "--batch-size 8`: once unbroken; once killed with SIGKILL (torchrun and both ranks) "
        f"after its checkpoint at step {at}, then run again with `--resume`.",
        "",
        "| run | final val centre | final val multi | final weights |",
        "|---|---|---|---|",
        f"| unbroken | {a['val_centre']} | {a['val_multi']} | |",
        f"| killed at step {at}, resumed | {b['val_centre']} | {b['val_multi']} | "
        f"{'bit-identical' if same else 'DIFFERENT'} |",
    ]


def _ray(*args: str) -> None:
    subprocess.run(["ray", *args], check=True, capture_output=True, timeout=180)


def start_cluster() -> None:
    os.environ.update(RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="disabled")
    _ray("start", "--head", "--node-ip-address", LOOPBACK, "--port", str(PORT), "--num-cpus",
         "1", "--include-dashboard=false", "--disable-usage-stats")  # fmt: skip
    _ray("start", "--address", ADDRESS, "--node-ip-address", LOOPBACK, "--num-cpus", "1")


def _killer(stop: threading.Event, killed: list, after: float) -> None:
    time.sleep(after)
    while not stop.is_set() and not killed:
        ps = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True).stdout
        for line in ps.splitlines():
            pid, _, args = line.strip().partition(" ")
            if args.startswith("ray::run_one"):
                os.kill(int(pid), signal.SIGKILL)
                killed.append(int(pid))
                break
        time.sleep(0.01)


def online(tmp: Path, seeds: int) -> list[str]:
    args = [*HALO, "bench", "online", "--fleets", "10x100", "--seeds", str(seeds), "--no-radio"]
    args += ["--no-faults", "--policies", POLICIES]
    ray = ["--engine", "ray", "--address", ADDRESS]
    busy = _busy()
    others = {}
    with Others() as other:
        wall = {"local": _run([*args, "--jobs", "2", "--output-dir", str(tmp / "on_local")])}
    others["local"] = other.seconds
    with Others() as other:
        wall["ray"] = _run([*args, *ray, "--output-dir", str(tmp / "on_ray")])
    others["ray"] = other.seconds
    stop, killed = threading.Event(), []
    thread = threading.Thread(target=_killer, args=(stop, killed, 5.0))
    thread.start()
    try:
        with Others() as other:
            wall["ray, a worker killed"] = _run([*args, *ray, "--output-dir", str(tmp / "on_kill")])
        others["ray, a worker killed"] = other.seconds
    finally:
        stop.set()
        thread.join()
    local = _measures(tmp / "on_local" / "online.csv")
    lines = [
        "## Online bench: the (10, 100) Table II cell on the local pool and on Ray",
        "",
        f"`halo bench online --fleets 10x100 --seeds {seeds} --no-radio --no-faults --policies "
        f"{POLICIES}`, with `--jobs 2` (local pool) or `--engine ray --address {ADDRESS}` (two "
        "raylets of one CPU each on this machine); the third run had one Ray worker killed "
        "(SIGKILL) while it ran a task, 5 s in. Rows compared on every column but the times "
        f"(`wall_s`, `replan_ms_*`); {busy}.",
        "",
        "| engine | runs | distinct runs | rows equal to the local engine's, deterministic "
        "policies | the same, oracle (a 1 s polish) | wall s | CPU s of other processes "
        "meanwhile (not told apart from Ray's own workers: local only) |",
        "|---|---|---|---|---|---|---|",
    ]
    runs = (("local", "on_local"), ("ray", "on_ray"), ("ray, a worker killed", "on_kill"))
    differ = {}
    for name, folder in runs:
        rows = _measures(tmp / folder / "online.csv")
        keys = {(r["policy"], r["hidden"], r["seed"]) for r in rows}
        pairs = list(zip(rows, local, strict=True))
        fixed = [a == b for a, b in pairs if b["policy"] not in TIMED]
        timed = [a == b for a, b in pairs if b["policy"] in TIMED]
        differ[name] = [(b["policy"], b["hidden"], b["seed"]) for a, b in pairs if a != b]
        lines.append(
            f"| {name} | {len(rows)} | {len(keys)} | {sum(fixed)} / {len(fixed)} | "
            f"{sum(timed)} / {len(timed)} | {wall[name]:.1f} | "
            + (f"{others[name]:.1f} |" if name == "local" else " |")
        )
    lines += ["", f"Worker processes killed: {len(killed)} (pid {killed})."]
    for name, rows in differ.items():
        if rows:
            lines += ["", f"Rows of `{name}` that differ from the local engine's: {rows}."]
    per = (wall["ray"] - wall["local"]) / len(local)
    lines += [
        "",
        f"Ray's wall time less the local pool's, per run: {per:+.3f} s (both on the same 2 cores).",
    ]
    return lines


def offline(tmp: Path, data: list[str]) -> list[str]:
    args = [*HALO, "bench", "offline", "--suite", "seed3333", *data, "--methods", "sweep"]
    wall = {"local": _run([*args, "--output-dir", str(tmp / "off_local")])}
    wall["ray"] = _run([*args, "--engine", "ray", "--address", ADDRESS, "--output-dir",
                        str(tmp / "off_ray")])  # fmt: skip
    a, b = (
        _measures(tmp / "off_local" / "seed3333.csv"),
        _measures(tmp / "off_ray" / "seed3333.csv"),
    )
    return [
        "## Offline bench: the seed-3333 suite, sweep",
        "",
        "`halo bench offline --suite seed3333 --methods sweep`, in this process (the default) "
        f"and with `--engine ray --address {ADDRESS}`; rows compared on every column but "
        "`runtime_s`.",
        "",
        "| engine | rows | rows equal to the local engine's | wall s |",
        "|---|---|---|---|",
        f"| local (this process) | {len(a)} | {len(a)} / {len(a)} | {wall['local']:.1f} |",
        f"| ray | {len(b)} | {sum(x == y for x, y in zip(a, b, strict=False))} / {len(a)} | "
        f"{wall['ray']:.1f} |",
    ]


def _noop(x):
    return x


def overhead(n: int = 400) -> list[str]:
    sys.path.insert(0, str(ROOT / "src"))
    from halo_vrp.bench.engine import LocalPool, RayEngine

    times = {}
    with LocalPool(2) as pool:
        list(pool.map_unordered(_noop, range(2)))  # workers started
        start = time.perf_counter()
        list(pool.map_unordered(_noop, range(n)))
        times["local pool (2 processes)"] = time.perf_counter() - start
    with RayEngine(ADDRESS) as ray:
        list(ray.map_unordered(_noop, range(2)))
        start = time.perf_counter()
        list(ray.map_unordered(_noop, range(n)))
        times["Ray (two raylets)"] = time.perf_counter() - start
    lines = [
        "## Cost of a task",
        "",
        f"{n} tasks that return their argument, through each engine's `map_unordered` (workers "
        "already started):",
        "",
        "| engine | ms per task |",
        "|---|---|",
    ]
    lines += [f"| {name} | {1000 * t / n:.2f} |" for name, t in times.items()]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--big-steps", type=int, default=100, help="steps of the batch-64 runs")
    parser.add_argument("--data", help="the shared benchmark sets (default: the bench's own)")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    from halo_vrp.bench.provenance import header

    command = shlex.join(["python", "benchmarks/scale_out.py", *sys.argv[1:]])
    data = ["--data", args.data] if args.data else []
    tmp = Path(tempfile.mkdtemp(prefix="scale_out_"))
    # the commit is read before any run, so a results file being written does not dirty it
    lines = ["# Scale-out on this machine", "", *header(command), ""]
    lines += [f"{os.cpu_count()} cores; torch and numba one thread per process.", ""]
    try:
        lines += [*ddp_throughput(tmp, args.steps, args.big_steps), ""]
        lines += [*ddp_resume(tmp), ""]
        start_cluster()
        lines += [*online(tmp, args.seeds), ""]
        lines += [*offline(tmp, data), ""]
        lines += overhead()
    finally:
        subprocess.run(["ray", "stop", "--force"], capture_output=True, timeout=180)
        shutil.rmtree(tmp, ignore_errors=True)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "scale_out.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT / 'scale_out.md'}")


if __name__ == "__main__":
    main()
