"""``halo mission``: a Zenoh router on loopback, the world and the robot processes of one
mission, and the world's result."""

from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from halo_vrp.errors import HaloError
from halo_vrp.kernels import BuildError, built
from halo_vrp.online.policies.registry import get_policy
from halo_vrp.online.robot.warm import warm_up
from halo_vrp.online.runtime.mission import Mission
from halo_vrp.online.runtime.transport import open_session


def free_endpoint() -> str:
    """A TCP endpoint on 127.0.0.1 that no one listens on (the OS picks the port)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def robot_groups(num_robots: int, processes: int) -> list[tuple[int, int]]:
    """``processes`` contiguous id ranges ``(first, last)`` covering ``num_robots`` robots."""
    processes = max(1, min(processes, num_robots))
    cuts = [round(k * num_robots / processes) for k in range(processes + 1)]
    return [(a, b - 1) for a, b in zip(cuts, cuts[1:], strict=False)]


def compile_for_robots(policy_name: str) -> None:
    """Compile once, in this process, what the robot processes of a ``policy_name`` mission
    will load: the ahead-of-time extension and, through numba's cache, the policy's other
    kernels. On a fresh install ten robot processes each compiling the same kernels on two
    cores took over two minutes."""
    policy = get_policy(policy_name)
    if policy.central:  # the world refuses it
        return
    try:
        built()
    except BuildError:
        pass  # each robot says why in one line, and runs numba's JIT
    warm_up(policy)


def run_mission(
    mission: Mission,
    json_path: str,
    *,
    processes: int,
    trace_path: str | None = None,
    deadline: float | None = None,
    hz: float | None = None,
    timeout: float = 3600.0,
) -> None:
    """Start a router, the world and ``processes`` robot processes; wait for the world (its
    own output, the answers' latency in real time, goes to this process's stderr)."""
    endpoint = free_endpoint()
    router = open_session(endpoint, mode="router", listen=True)
    me = [sys.executable, "-m", "halo_vrp"]
    with tempfile.TemporaryDirectory(prefix="halo-mission-") as tmp:
        path = Path(tmp) / "mission.json"
        mission.write(path)
        world_cmd = [
            *me,
            "world",
            "--mission",
            str(path),
            "--connect",
            endpoint,
            "--json",
            json_path,
        ]
        if trace_path:
            world_cmd += ["--trace", trace_path]
        if deadline is not None:
            world_cmd += ["--deadline", str(deadline)]
        world_cmd += ["--lockstep"] if hz is None else ["--hz", str(hz)]
        world = subprocess.Popen(world_cmd, stderr=subprocess.PIPE, text=True)
        compile_for_robots(mission.policy)
        robots = [
            subprocess.Popen(
                [*me, "robot", "--mission", str(path), "--ids", f"{a}-{b}", "--connect", endpoint]
            )
            for a, b in robot_groups(mission.config.num_robots, processes)
        ]
        try:
            _, err = world.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            world.kill()
            raise HaloError(f"the world did not finish within {timeout:g} s") from None
        finally:
            deadline = time.monotonic() + 10.0
            for p in robots:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.kill()
            router.close()
    lines = (err or "").strip().splitlines()
    if world.returncode != 0:
        raise HaloError(f"the world process failed: {lines[-1] if lines else world.returncode}")
    for line in lines:
        print(line, file=sys.stderr)
