import numpy as np
import pytest
import torch

from halo_vrp import generate
from halo_vrp.errors import HaloError
from halo_vrp.model import HaloNet, ModelConfig
from halo_vrp.policy import allocate, greedy_lengths
from halo_vrp.routing.numba_router import NumbaRouter

ROUTER = NumbaRouter(kicks=0)


def _net(name="default"):
    torch.manual_seed(0)
    return HaloNet(ModelConfig.named(name)).eval()


@pytest.mark.parametrize("decode", ["greedy", "sample"])
@pytest.mark.parametrize("depot", ["centre", "per-robot"])
def test_valid_solution(decode, depot):
    inst = generate(40, 4, seed=1, depot=depot)
    sol = allocate(_net(), inst, decode=decode, samples=4, seed=0, router=ROUTER)
    sol.validate()
    assert len(sol.routes) == 4
    assert sol.makespan() >= inst.lower_bound() - 1e-9
    assert sol.runtime_s > 0
    # the makespan recomputed from the routes equals the batched routing of the greedy lengths
    if decode == "greedy":
        lengths = greedy_lengths(
            _net(), inst.tasks[None], inst.robot_starts[None], inst.robot_depots[None], ROUTER
        )
        assert sol.makespan() == pytest.approx(lengths.max())


def test_best_of_k_not_worse_than_greedy():
    inst = generate(60, 5, seed=2)
    net = _net()
    greedy = allocate(net, inst, router=ROUTER)
    best = allocate(net, inst, decode="sample", samples=16, seed=3, router=ROUTER)
    assert best.makespan() <= greedy.makespan() + 1e-12


def test_same_seed_same_result():
    inst = generate(50, 3, seed=4, depot="per-robot")
    net = _net()
    a = allocate(net, inst, decode="sample", samples=8, seed=7, router=ROUTER)
    b = allocate(net, inst, decode="sample", samples=8, seed=7, router=ROUTER)
    assert all(np.array_equal(x, y) for x, y in zip(a.routes, b.routes, strict=True))


def test_one_robot_and_empty():
    inst = generate(10, 1, seed=0)
    allocate(_net("paper"), inst, router=ROUTER).validate()
    from halo_vrp import Instance

    empty = Instance(np.zeros((0, 2)), np.full((1, 2), 0.5), 3)
    sol = allocate(_net(), empty, router=ROUTER)
    assert sol.makespan() == 0


def test_bad_decode():
    with pytest.raises(HaloError):
        allocate(_net(), generate(5, 2), decode="beam")
