"""On board: missions whose world and robots are processes over Zenoh, beside ``halo simulate``.

    python benchmarks/onboard.py [--output-dir benchmarks/results/onboard] [--parts ...]

Three parts, each mission on loopback with a Zenoh router, the world and the robot processes:

- ``lockstep``: (10, 100), seeds 0-4, ``own-route`` and ``halo``, 10 robot processes: the
  result JSON (completion, makespans, messages, ...) and the trace (every route) against
  ``halo simulate``'s for the same options, and both wall times;
- ``fleet``: (100, 1000), seed 0, ``own-route``, 100 robots in 10 processes: tasks done, and
  each robot process's peak memory as it reports it, beside the floor of a process that only
  runs the router (ahead of time, as robots do, and with numba's JIT);
- ``realtime``: (10, 100), seed 0, ``own-route`` and ``halo``, 10 processes, 10 steps a
  second: tasks done, makespans beside lock-step's, and the latency from the world sending a
  robot its inbox (its neighbours' messages) to taking its answer (its plan), p50 and p95;
- ``faults``: (10, 100), seed 0, ``own-route``, 10 processes: ``kill -9`` of robots 3 and 7
  once the mission's clock passes 0.9 (a third of its makespan), robot 7's process started
  again at 1.2: tasks done, duplicate arrivals, what the world logged.

Writes ``onboard.md`` and ``onboard.json`` in the output directory.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from halo_vrp.bench.provenance import header
from halo_vrp.online import SimConfig
from halo_vrp.online.runtime.launch import compile_for_robots, free_endpoint, robot_groups
from halo_vrp.online.runtime.mission import Mission
from halo_vrp.online.runtime.schema import decode, key
from halo_vrp.online.runtime.transport import Inbox, open_session

HALO = [sys.executable, "-m", "halo_vrp"]
PEAK = re.compile(r"robots? (\d+)-?(\d*): done, peak memory (\d+) MiB")


def _without_times(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("replan_ms_mean", "replan_ms_p95")}


def mission(
    config: SimConfig, policy: str, processes: int, tmp: Path, faults=None, hz: float | None = None
) -> dict:
    """Run one mission by hand (lock-step, or ``hz`` steps a second); ``faults``: ``(t_kill,
    robots, t_back, robot)``."""
    Mission.new(config, policy, name="bench").write(tmp / "m.json")
    endpoint = free_endpoint()
    router = open_session(endpoint, mode="router", listen=True)
    world = subprocess.Popen(
        [*HALO, "world", "--mission", str(tmp / "m.json"), "--connect", endpoint,
         "--json", str(tmp / "run.json"), "--trace", str(tmp / "trace.json"), "--deadline", "5",
         *(["--lockstep"] if hz is None else ["--hz", str(hz)])],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip

    compile_for_robots(policy)  # as ``halo mission`` does

    def robots(a: int, b: int) -> subprocess.Popen:
        return subprocess.Popen(
            [*HALO, "robot", "--mission", str(tmp / "m.json"), "--ids", f"{a}-{b}",
             "--connect", endpoint],
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip

    procs = {a: robots(a, b) for a, b in robot_groups(config.num_robots, processes)}
    ranges = dict(robot_groups(config.num_robots, processes))
    events, start = [], time.perf_counter()
    if faults is not None:
        t_kill, victims, t_back, again = faults
        watch = open_session(endpoint)
        clock = Inbox(watch, key("bench", 0, "obs"))
        stage = 0
        while world.poll() is None and stage < 2:
            sample = clock.get(0.5)
            if sample is None:
                continue
            obs = decode(sample[1], "obs")
            t = float(obs["t"])
            if int(obs["world"]) == 0 and stage == 0 and t >= t_kill:
                for i in victims:
                    os.kill(procs[i].pid, signal.SIGKILL)
                events.append(f"kill -9 of robots {list(victims)} at t = {t:.2f}")
                stage = 1
            elif int(obs["world"]) == 0 and stage == 1 and t >= t_back:
                procs[-1] = robots(again, ranges[again])
                events.append(f"robot {again} started again at t = {t:.2f}")
                stage = 2
        watch.close()
    _, world_log = world.communicate()
    wall = time.perf_counter() - start
    peaks = {}
    for p in procs.values():
        try:
            _, log = p.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            log = ""
        for a, b, mib in PEAK.findall(log or ""):
            peaks[f"{a}-{b}"] = int(mib)
    router.close()
    if world.returncode != 0:
        raise SystemExit(f"the world failed: {world_log.strip().splitlines()[-1:]}")
    events += [line for line in world_log.splitlines() if "crashed" in line or "rejoined" in line]
    latency = [line for line in world_log.splitlines() if "latency" in line]
    result = json.loads((tmp / "run.json").read_text())
    return dict(result=result, trace=json.loads((tmp / "trace.json").read_text()), wall_s=wall,
                peaks_mib=peaks, events=events, latency=latency)  # fmt: skip


def simulated(config: SimConfig, policy: str, tmp: Path) -> dict:
    cmd = [*HALO, "simulate", "--robots", str(config.num_robots), "--tasks",
           str(config.num_tasks), "--policy", policy, "--seed", str(config.seed),
           "--json", str(tmp / "sim.json"), "--trace", str(tmp / "simtrace.json")]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.perf_counter() - start
    return dict(result=json.loads((tmp / "sim.json").read_text()),
                trace=json.loads((tmp / "simtrace.json").read_text()), wall_s=wall)  # fmt: skip


def part_lockstep(rows: list, lines: list) -> None:
    lines += ["## Lock-step against `halo simulate`: (10, 100), 10 robot processes", "",
              "| policy | seed | result | trace | makespan | mission s | simulate s |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    for policy in ("own-route", "halo"):
        for seed in range(5):
            config = SimConfig(10, 100, seed=seed)
            with tempfile.TemporaryDirectory() as tmp:
                got = mission(config, policy, 10, Path(tmp))
                ref = simulated(config, policy, Path(tmp))
            same = _without_times(got["result"]) == _without_times(ref["result"])
            traced = got["trace"] == ref["trace"]
            rows.append(dict(part="lockstep", policy=policy, seed=seed, same_result=same,
                             same_trace=traced, mission_s=got["wall_s"], simulate_s=ref["wall_s"],
                             makespan=got["result"]["makespan"]))  # fmt: skip
            lines.append(
                f"| {policy} | {seed} | {'same' if same else 'DIFFERENT'} | "
                f"{'same' if traced else 'DIFFERENT'} | {got['result']['makespan']:.4f} | "
                f"{got['wall_s']:.1f} | {ref['wall_s']:.1f} |"
            )
            print(lines[-1], flush=True)
    lines.append("")


# what a process running the router needs before it holds a robot: Python, numpy and the
# router, taken from the ahead-of-time build as a robot process does (AHEAD) or from numba's JIT
FLOOR = (
    "import numpy as np; from halo_vrp import kernels; {switch}"
    "from halo_vrp.routing.numba_router import NumbaRouter; "
    "from halo_vrp.online.runtime.robot_node import peak_mib; "
    "NumbaRouter().route(np.full((1, 2), .5), np.full((1, 2), .5), np.random.rand(1, 3, 2), "
    "np.array([3])); print(round(peak_mib()))"
)
AHEAD = "assert kernels.use_ahead_of_time(); "


def floor_mib(switch: str) -> int:
    code = FLOOR.format(switch=switch)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(done.stdout)


def part_fleet(rows: list, lines: list) -> None:
    config = SimConfig(100, 1000, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        got = mission(config, "own-route", 10, Path(tmp))
    floor, jit_floor = floor_mib(AHEAD), floor_mib("")
    r, peaks = got["result"], got["peaks_mib"]
    row = dict(part="fleet", result=_without_times(r), peaks_mib=peaks, wall_s=got["wall_s"],
               floor_mib=floor, jit_floor_mib=jit_floor)  # fmt: skip
    rows.append(row)
    mib = ", ".join(f"{v} MiB" for v in peaks.values())
    lines += [
        "## A large fleet: (100, 1000), `own-route`, 100 robots in 10 processes",
        "",
        f"Tasks done {r['tasks_completed']} of {r['tasks_total']} (complete: {r['complete']}), "
        f"makespan {r['makespan']:.4f}, {got['wall_s']:.0f} s wall. Peak memory per robot "
        f"process (10 robots each): {mib}. Of that, Python with numpy running the "
        f"ahead-of-time router once, before any robot or Zenoh: {floor} MiB (with numba's JIT "
        f"router instead: {jit_floor} MiB).",
        "",
    ]
    print(lines[-2], flush=True)


def part_realtime(rows: list, lines: list) -> None:
    lines += ["## Real time: (10, 100), 10 steps a second, 10 robot processes", "",
              "| policy | tasks done | makespan | lock-step | without the beacon | lock-step "
              "| answer latency |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for policy in ("own-route", "halo"):
        config = SimConfig(10, 100, seed=0)
        with tempfile.TemporaryDirectory() as tmp:
            got = mission(config, policy, 10, Path(tmp), hz=10.0)
            ref = mission(config, policy, 10, Path(tmp))
        r, q = got["result"], ref["result"]
        late = got["latency"][0].split(": ", 1)[-1] if got["latency"] else "none"
        rows.append(dict(part="realtime", policy=policy, result=_without_times(r), latency=late))
        lines.append(
            f"| {policy} | {r['tasks_completed']} of {r['tasks_total']} | {r['makespan']:.4f} | "
            f"{q['makespan']:.4f} | {r['makespan_local']:.4f} | {q['makespan_local']:.4f} | "
            f"{late} |"
        )
        print(lines[-1], flush=True)
    lines.append("")


def part_faults(rows: list, lines: list) -> None:
    config = SimConfig(10, 100, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        got = mission(config, "own-route", 10, Path(tmp), faults=(0.9, (3, 7), 1.2, 7))
    r = got["result"]
    rows.append(dict(part="faults", result=_without_times(r), events=got["events"]))
    lines += ["## Faults: (10, 100), `own-route`, 10 processes, two killed, one started again", "",
              *[f"- {e}" for e in got["events"]],
              f"- tasks done {r['tasks_completed']} of {r['tasks_total']}, complete "
              f"{r['complete']} (status {r['status']} / {r['status_local']}), makespan "
              f"{r['makespan']:.4f}, without the beacon {r['makespan_local']:.4f}, duplicate "
              f"arrivals {r['duplicate_arrivals']} (each task is done once: a later arrival is a "
              "duplicate, not a second completion)", ""]  # fmt: skip
    print("\n".join(lines[-4:]), flush=True)


PARTS = {
    "lockstep": part_lockstep,
    "fleet": part_fleet,
    "realtime": part_realtime,
    "faults": part_faults,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--output-dir", default="benchmarks/results/onboard")
    ap.add_argument("--parts", default=",".join(PARTS))
    args = ap.parse_args()
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows: list = []
    command = "python benchmarks/onboard.py " + " ".join(sys.argv[1:])
    lines = ["# On board over Zenoh (`benchmarks/onboard.py`)", "", *header(command.strip()), ""]
    for name in args.parts.split(","):
        PARTS[name](rows, lines)
    (out / "onboard.json").write_text(json.dumps(rows, indent=1) + "\n")
    (out / "onboard.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
