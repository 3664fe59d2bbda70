import numba
import numpy as np
import pytest
import torch

from halo_vrp.errors import HaloError
from halo_vrp.generate import generate
from halo_vrp.routing import NumbaRouter
from halo_vrp.solve import solve
from halo_vrp.threads import SERIAL_BELOW_TASKS, pools, solve_threads


def test_small_solves_run_on_one_thread():
    assert solve_threads(SERIAL_BELOW_TASKS - 1) == 1
    assert solve_threads(SERIAL_BELOW_TASKS) == numba.config.NUMBA_NUM_THREADS
    assert solve_threads(50, threads=3) == 3
    with pytest.raises(HaloError, match="threads"):
        solve_threads(50, threads=0)


def test_pools_set_and_restore_both_libraries():
    before = numba.get_num_threads(), torch.get_num_threads()
    with pools(1):
        assert numba.get_num_threads() == torch.get_num_threads() == 1
    assert (numba.get_num_threads(), torch.get_num_threads()) == before


def test_serial_and_parallel_routes_are_the_same():
    rng = np.random.default_rng(0)
    tasks = rng.random((9, 40, 2))
    counts = rng.integers(0, 41, size=9)
    args = rng.random((9, 2)), rng.random((9, 2)), tasks, counts
    router = NumbaRouter()
    with pools(1):
        serial = router.route(*args)
    with pools(2):
        parallel = router.route(*args)
    for a, b in zip(serial, parallel, strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("method", ["halo", "sweep"])
def test_threads_do_not_change_the_solution(method):
    inst = generate(60, 4, seed=1)
    one, two = (solve(inst, method, threads=t).solution for t in (1, 2))
    assert one.makespan() == two.makespan()
    assert [r.tolist() for r in one.routes] == [r.tolist() for r in two.routes]
