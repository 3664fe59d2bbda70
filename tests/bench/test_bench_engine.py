import csv
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from halo_vrp.bench.engine import Engine, LocalPool, make_engine
from halo_vrp.bench.partial import read_partial
from halo_vrp.cli import main
from halo_vrp.errors import HaloError

ONLINE = ["bench", "online", "--fleets", "2x6", "--seeds", "2", "--no-radio", "--no-faults"]
ONLINE += ["--policies", "halo,own-route,greedy,cbba"]
OFFLINE = ["bench", "offline", "--suite", "paper", "--instances", "1", "--methods", "sweep,halo"]


def _measures(path, timing=("wall_s", "runtime_s")) -> list[dict]:
    """A results file's rows without the times (the only cells an engine may change)."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k not in timing and "_ms_" not in k} for r in rows]


def _square(x: int) -> int:
    return x * x


def test_engines_map_every_item_once():
    assert sorted(Engine().map_unordered(_square, range(5))) == [0, 1, 4, 9, 16]
    with LocalPool(2) as pool:
        assert sorted(pool.map_unordered(_square, range(5))) == [0, 1, 4, 9, 16]
    with pytest.raises(HaloError, match="--engine ray"):
        make_engine("local", address="127.0.0.1:6379")
    with pytest.raises(HaloError, match="unknown engine"):
        make_engine("slurm")


def test_ray_missing_is_one_error_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails as if not installed
    for args in (ONLINE, OFFLINE):
        assert main([*args, "--engine", "ray", "--output-dir", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("halo: error: --engine ray needs Ray")
        assert 'pip install -e ".[cluster]"' in err[0]


def test_offline_bench_resumes_a_killed_run(tmp_path, capsys):
    assert main([*OFFLINE, "--output-dir", str(tmp_path / "whole")]) == 0
    whole = (tmp_path / "whole" / "paper.csv").read_text().splitlines(keepends=True)
    killed = tmp_path / "killed"
    killed.mkdir()  # killed after three runs, halfway through writing the fourth
    (killed / "paper.partial.csv").write_text("".join([*whole[:4], whole[4][:25]]))
    capsys.readouterr()
    assert main([*OFFLINE, "--output-dir", str(killed)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main([*OFFLINE, "--output-dir", str(killed), "--resume"]) == 0
    again = (killed / "paper.csv").read_text().splitlines(keepends=True)
    assert again[:4] == whole[:4]  # kept as they were, times too: not run again
    assert _measures(killed / "paper.csv") == _measures(tmp_path / "whole" / "paper.csv")
    assert not (killed / "paper.partial.csv").exists()
    assert "3 runs resumed" in (killed / "paper.md").read_text()
    # the partial file's cells come back as the bench made them
    typed = read_partial(tmp_path / "whole" / "paper.csv", text=("instance", "failed"))
    assert typed[0]["failed"] == "" and isinstance(typed[0]["makespan"], float)


def test_offline_bench_rows_with_a_budget_on_chosen_settings(tmp_path, capsys):
    base = [
        "bench",
        "offline",
        "--suite",
        "paper",
        "--instances",
        "1",
        "--output-dir",
        str(tmp_path),
    ]
    rows = "sweep,anytime-0.02s,anytime@sweep"
    assert main([*base, "--settings", "n=50 m=10", "--methods", rows]) == 0
    with open(tmp_path / "paper.csv") as f:
        got = list(csv.DictReader(f))
    assert [r["method"] for r in got] == rows.split(",")
    assert {r["setting"] for r in got} == {"n=50 m=10"}
    assert float(got[1]["budget_s"]) == 0.02 and float(got[2]["budget_s"]) > 0
    assert all(float(r["makespan"]) >= float(r["lower_bound"]) for r in got)
    for bad, message in (
        (["--methods", "anytime-fast"], "unknown method row"),
        (["--settings", "n=7 m=1"], "has no setting"),
    ):
        capsys.readouterr()
        assert main([*base, *bad]) == 2
        assert message in capsys.readouterr().err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# Ray turns 127.0.0.1 into the machine's outward address; 127.0.0.2 is loopback too and kept
LOOPBACK = "127.0.0.2"


@pytest.fixture(scope="module")
def two_raylets():
    """A Ray cluster of two raylets of one CPU each on this machine, on loopback only."""
    pytest.importorskip("ray")
    ray_cli = shutil.which("ray") or pytest.skip("no ray command")
    port = _free_port()
    address = f"{LOOPBACK}:{port}"
    # a private test cluster: no usage reports, no token (nothing outside loopback reaches it)
    env = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    head = [ray_cli, "start", "--head", "--node-ip-address", LOOPBACK, "--port", str(port)]
    head += ["--num-cpus", "1", "--include-dashboard=false", "--disable-usage-stats"]
    worker = [ray_cli, "start", "--address", address, "--node-ip-address", LOOPBACK]
    worker += ["--num-cpus", "1"]
    try:
        for cmd in (head, worker):
            subprocess.run(cmd, check=True, capture_output=True, timeout=120)
        yield address
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.mark.slow  # a Ray cluster
def test_ray_bench_on_two_raylets_gives_the_local_rows(two_raylets, tmp_path):
    ray = ["--engine", "ray", "--address", two_raylets]
    for args, name in ((ONLINE, "online.csv"), (OFFLINE, "paper.csv")):
        assert main([*args, "--jobs", "2", "--output-dir", str(tmp_path / "local")]) == 0
        assert main([*args, *ray, "--output-dir", str(tmp_path / "ray")]) == 0
        assert _measures(tmp_path / "ray" / name) == _measures(tmp_path / "local" / name)
    text = (tmp_path / "ray" / "online.md").read_text()
    assert "Ray tasks on 2 node(s), 2 CPUs" in text and "Commit: `" in text


def _kill_one_running(name: str, stop: threading.Event, killed: list[int]) -> None:
    """SIGKILL the first Ray worker seen running a task of ``name`` (its process title)."""
    while not stop.is_set() and not killed:
        ps = subprocess.run(["ps", "-eo", "pid=,args="], capture_output=True, text=True).stdout
        for line in ps.splitlines():
            pid, _, args = line.strip().partition(" ")
            if args.startswith(f"ray::{name}"):
                os.kill(int(pid), signal.SIGKILL)
                killed.append(int(pid))
                break
        time.sleep(0.01)


@pytest.mark.slow  # a Ray cluster
def test_ray_bench_survives_a_killed_worker(two_raylets, tmp_path):
    # runs of about a second each (the OR-Tools horizon re-solves at every completion), so
    # the kill lands in one
    args = ["bench", "online", "--fleets", "3x12", "--seeds", "2", "--no-radio", "--no-faults"]
    args += ["--policies", "ortools-rh,halo", "--engine", "ray", "--address", two_raylets]
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_one_running, args=("run_one", stop, killed))
    killer.start()
    try:
        assert main([*args, "--output-dir", str(tmp_path)]) == 0
    finally:
        stop.set()
        killer.join()
    assert killed, "no worker was seen running a task"
    with (tmp_path / "online.csv").open() as f:
        rows = list(csv.DictReader(f))
    runs = [(r["policy"], r["hidden"], r["seed"]) for r in rows]
    assert len(runs) == len(set(runs)) == 2 * 3 * 2  # every run once: policies, hidden, seeds
