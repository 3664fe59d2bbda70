"""The ahead-of-time kernels give the JIT's results, and a robot process never loads numba.

A process that called ``use_ahead_of_time`` stays that way, so each of those runs in a child
process; this process runs numba's JIT for the reference.
"""

import json
import subprocess
import sys
from importlib import import_module

import numpy as np
import pytest

from halo_vrp import kernels
from halo_vrp.online.policies.greedy import nearest_chain

AHEAD = "import json, sys\nfrom halo_vrp import kernels\nassert kernels.use_ahead_of_time()\n"

# random problems of 1 to 120 tasks, open paths and tours, by coordinates and by a cost matrix
ROUTES = """
import numpy as np
from halo_vrp.routing import NumbaRouter

def routes():
    rng, out = np.random.default_rng(7), []
    for c in (1, 2, 3, 5, 8, 11, 12, 20, 35, 60, 120):
        for router in (NumbaRouter(), NumbaRouter(kicks=0, seed=3)):
            tasks, counts = rng.random((2, c, 2)), np.array([c, max(1, c // 2)])
            starts, ends = rng.random((2, 2)), rng.random((2, 2))
            ends[1] = starts[1]
            order, length = router.route(starts, ends, tasks, counts)
            out.append([order.tolist(), length.tolist()])
            pts = rng.random((c + 2, 2))
            costs = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
            nodes = np.arange(2, c + 2)[None]
            order, length = router.route_costs(costs, [0], [1], nodes, [c])
            out.append([order.tolist(), length.tolist()])
    return out
"""

SIMULATIONS = """
from halo_vrp.online import SimConfig, simulate

def simulations():
    out = {}
    for policy in ("own-route", "greedy", "cbba"):
        for seed in (0, 1):
            config = SimConfig(4, 30, hidden=0.25, comm_radius=0.3, message_loss=0.2, seed=seed)
            d = simulate(config, policy, trace=True)
            r = d.to_dict()
            out[f"{policy} {seed}"] = [
                {k: v for k, v in r.items() if not k.startswith("replan_ms")}, d.trace.to_dict()
            ]
    return out
"""


# the offline solve's command line: the sweep, the halo decode (its load rounds), route times
SOLVES = """
from dataclasses import replace
from halo_vrp import generate, solve

def solves():
    out = []
    for n, m, depot in ((40, 3, "centre"), (90, 5, "uniform"), (60, 6, "per-robot")):
        for seed in (0, 1):
            inst = generate(n, m, seed=seed, depot=depot)
            for method, extra in (("sweep", {}), ("halo", {}), ("halo", {"samples": 2})):
                r = solve(inst, method, **extra)
                out.append([r.method, [x.tolist() for x in r.solution.routes],
                            r.solution.route_lengths().tolist()])
    timed = replace(generate(30, 2, seed=4), service=[0.1] * 30, speeds=[1.0, 2.0])
    r = solve(timed, "halo")
    out.append([[x.tolist() for x in r.solution.routes], r.solution.route_lengths().tolist()])
    return out
"""


def _ahead(code: str, env: dict | None = None) -> object:
    """What ``code``, run in a process that uses the ahead-of-time kernels, prints last."""
    done = subprocess.run(
        [sys.executable, "-c", AHEAD + code], capture_output=True, text=True, env=env
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def _here(source: str, name: str):
    """``source``'s ``name()`` here, on numba's JIT with one thread: its serial kernels, which
    the extension holds (a parallel kernel may add a length's legs in another order)."""
    from halo_vrp.threads import pools

    assert kernels._ahead is None  # the reference is numba's JIT
    scope: dict = {}
    exec(source, scope)
    with pools(1):
        return scope[name]()


def test_the_ahead_of_time_router_gives_the_jits_routes():
    got = _ahead(ROUTES + "print(json.dumps(routes()))")
    want = json.loads(json.dumps(_here(ROUTES, "routes")))
    assert [order for order, _ in got] == [order for order, _ in want]
    # the same orders; a length may differ in its last bit where numba compiled the kernel in
    # this process rather than loading it from its cache (seen on a cold cache, one matrix
    # route in 44: 3.8437002740214883 against 3.8437002740214887)
    lengths = [np.array(length) for _, length in got], [np.array(length) for _, length in want]
    for a, b in zip(*lengths, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=0)


def test_ahead_of_time_solves_equal_the_jits():
    got = _ahead(SOLVES + "print(json.dumps(solves()))")
    assert got == json.loads(json.dumps(_here(SOLVES, "solves")))


def test_a_warm_sweep_solve_loads_no_numba(tmp_path):
    for method in ("sweep", "halo"):
        argv = ["-m", "halo_vrp", "solve", "--method", method, "--output-dir", str(tmp_path)]
        done = subprocess.run([sys.executable, "-X", "importtime", *argv], capture_output=True,
                              text=True, check=True)  # fmt: skip
        loaded = {line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines()}
        assert "numba" not in loaded and "torch" not in loaded and "scipy.optimize" not in loaded
        assert (
            tmp_path / f"default_n100_m5.{'sweep' if method == 'sweep' else 'halo-turns4'}.json"
        ).exists()


def test_ahead_of_time_simulations_equal_the_jits():
    # own-route's router, greedy's chains, CBBA's auction and the robots' message merge
    got = _ahead(SIMULATIONS + "print(json.dumps(simulations()))")
    assert got == json.loads(json.dumps(_here(SIMULATIONS, "simulations")))


def test_a_robot_process_never_loads_numba():
    code = (
        "from halo_vrp.online.runtime import robot_node\n"
        "from halo_vrp.online.policies.registry import get_policy\n"
        "from halo_vrp.online.robot.warm import warm_up\n"
        "for name in ('own-route', 'greedy', 'cbba'):\n"
        "    warm_up(get_policy(name))\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
        "('numba', 'llvmlite', 'torch'))))"
    )
    assert _ahead(code) == []


def test_wrong_arguments_are_refused_and_the_switch_comes_first():
    code = (
        "import numpy as np\n"
        "from halo_vrp.online.policies.greedy import _nearest_chain\n"
        "out = [_nearest_chain(0, 0.0, np.zeros((2, 2))).tolist()]\n"
        "for bad in (np.zeros((2, 2), np.float32), np.zeros((2, 4))[:, ::2], np.zeros(4)):\n"
        "    try:\n"
        "        _nearest_chain(0.0, 0.0, bad)\n"
        "    except TypeError as e:\n"
        "        out.append(str(e))\n"
        "print(json.dumps(out))"
    )
    got = _ahead(code)
    assert got[0] == [0, 1]
    assert len(got) == 4 and all("wants a C-contiguous 2-d float64 array" in e for e in got[1:])
    nearest_chain(np.zeros(2), np.eye(2))
    with pytest.raises(RuntimeError, match="after the JIT compiled"):
        kernels.use_ahead_of_time()  # this process has run the JIT's chain


def test_every_kernel_with_a_signature_is_in_the_build():
    for name in ("halo_vrp.baselines.polish", "halo_vrp.online.policies.roster", *kernels.SOURCES):
        import_module(name)
    signed = {k.py_func.__module__ for k in kernels._REGISTRY.values() if k.signature}
    assert signed == set(kernels.SOURCES)


@pytest.mark.slow
def test_without_a_c_compiler_the_jit_runs_and_says_so(tmp_path):
    code = (
        "import json, logging, sys\n"
        "import numpy as np\n"
        "from halo_vrp import kernels\n"
        "from halo_vrp.online.policies.greedy import nearest_chain\n"
        "logging.basicConfig()\n"
        "print(json.dumps([kernels.use_ahead_of_time(), "
        "nearest_chain(np.zeros(2), np.eye(2)).tolist(), 'numba' in sys.modules]))"
    )
    env = {"PATH": "/usr/bin:/bin", "CC": str(tmp_path / "no-cc"), "XDG_CACHE_HOME": str(tmp_path)}
    env["PYTHONPATH"] = ":".join(sys.path)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.splitlines()[-1]) == [False, [0, 1], True]
    warnings = [line for line in done.stderr.splitlines() if "no ahead-of-time kernels" in line]
    assert len(warnings) == 1
    assert not list((tmp_path / "halo-vrp" / "kernels").glob("*/manifest.json"))


def test_an_unwritable_cache_is_one_line_and_the_jit(tmp_path):
    (tmp_path / "file").write_text("")  # a cache root that is not a folder
    code = (
        "import json, logging\n"
        "from halo_vrp import kernels\n"
        "logging.basicConfig()\n"
        "print(json.dumps(kernels.use_ahead_of_time()))"
    )
    env = {"PATH": "/usr/bin:/bin", "XDG_CACHE_HOME": str(tmp_path / "file")}
    env["PYTHONPATH"] = ":".join(sys.path)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) is False
    assert done.stderr.count("no ahead-of-time kernels (cannot write") == 1
    assert "Traceback" not in done.stderr
