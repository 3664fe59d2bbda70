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


@pytest.mark.parametrize("depot", ["centre", "per-robot"])
def test_balanced_valid_deterministic_and_not_worse_than_greedy(depot):
    inst = generate(60, 5, seed=5, depot=depot)
    net = _net()
    greedy = allocate(net, inst, router=ROUTER)
    a = allocate(net, inst, decode="balance", rounds=4, turns=3, router=ROUTER)
    b = allocate(net, inst, decode="balance", rounds=4, turns=3, router=ROUTER)
    a.validate()
    assert a.method == "halo-balance"
    # turn 0, round 0 is the greedy allocation, and the best allocation tried is kept
    assert a.makespan() <= greedy.makespan() + 1e-12
    assert all(np.array_equal(x, y) for x, y in zip(a.routes, b.routes, strict=True))


def _skewed(n, m, seed, robot, bias):
    """``log P`` (1, n, m) where most tasks prefer ``robot``, and a router whose route length is
    the robot's task count (assign (T, n) -> lengths (T, m))."""
    scores = np.random.default_rng(seed).normal(size=(1, n, m))
    scores[..., robot] += bias
    logp = scores - np.log(np.exp(scores).sum(-1, keepdims=True))

    def counts(assign):
        return np.stack([np.bincount(a, minlength=m) for a in assign]).astype(float)

    return logp, counts


def test_balanced_prices_move_tasks_off_the_long_route():
    from halo_vrp.policy import balanced_assignments

    n, m = 30, 3
    logp, counts = _skewed(n, m, seed=0, robot=0, bias=2.0)
    tried, lengths = balanced_assignments(logp, counts, rounds=8, step=1.0, decay=0.9, fine=0)
    assert tried.shape == (8, n) and lengths.shape == (8, m)
    np.testing.assert_array_equal(tried[0], logp[0].argmax(-1))  # round 0: the plain argmax
    assert lengths[0, 0] > 2 * n / 3
    assert lengths[-1].max() <= n / 3 + 1  # the prices even the counts out
    np.testing.assert_array_equal(lengths, counts(tried))


def test_fine_rounds_move_the_least_held_tasks_of_the_longest_route():
    from halo_vrp.policy import balanced_assignments

    n, m = 40, 4
    logp, counts = _skewed(n, m, seed=1, robot=2, bias=1.5)
    tried, lengths = balanced_assignments(logp, counts, rounds=1, fine=1)
    assert tried.shape == (2, n)
    first, second = tried
    own = np.flatnonzero(first == 2)
    assert lengths[0].argmax() == 2
    held = logp[0, own, 2] - np.delete(logp[0, own], 2, axis=1).max(axis=1)
    excess = (lengths[0, 2] - lengths[0].mean()) / lengths[0, 2]
    q = max(1, round(0.5 * len(own) * excess))
    moved = np.flatnonzero(first != second)
    # exactly the q least-held tasks leave robot 2, each to its next-best robot, nothing else
    np.testing.assert_array_equal(np.sort(moved), np.sort(own[np.argsort(held)[:q]]))
    alt = logp[0, moved].copy()
    alt[:, 2] = -np.inf
    np.testing.assert_array_equal(second[moved], alt.argmax(-1))
    assert lengths[1, 2] == lengths[0, 2] - q


def test_balanced_bad_arguments():
    from halo_vrp.solve import SolveOptions

    with pytest.raises(HaloError):
        allocate(_net(), generate(5, 2), decode="balance", rounds=0)
    with pytest.raises(HaloError):
        allocate(_net(), generate(5, 2), decode="balance", fine=-1)
    with pytest.raises(HaloError):
        SolveOptions(balance=-1)
    with pytest.raises(HaloError):
        SolveOptions(balance=4, samples=8)


def test_bench_balance_rows_use_the_default_rounds():
    from halo_vrp.bench.offline import ROWS
    from halo_vrp.policy import BALANCE_ROUNDS

    assert ROWS["halo-balance"].balance == BALANCE_ROUNDS
    assert ROWS["halo-balance+polish"].balance == BALANCE_ROUNDS
