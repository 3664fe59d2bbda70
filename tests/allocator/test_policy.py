import numpy as np
import pytest
import torch

from halo_vrp import generate
from halo_vrp.allocator.decode import (
    LOAD_DECAY,
    LOAD_PRICE,
    decode_name,
    load_gains,
    sample_allocations,
    turn_shifts,
)
from halo_vrp.allocator.graph import build_graph
from halo_vrp.allocator.load_rounds import hull_load
from halo_vrp.allocator.model import HaloNet, ModelConfig, masked_log_softmax
from halo_vrp.allocator.policy import allocate, greedy_lengths, load_feedback, log_probs
from halo_vrp.errors import HaloError
from halo_vrp.routing.base import route_allocation
from halo_vrp.routing.numba_router import NumbaRouter

ROUTER = NumbaRouter(kicks=0)


def _net(name="default"):
    torch.manual_seed(0)
    return HaloNet(ModelConfig.named(name)).eval()


@pytest.mark.parametrize("turns, samples", [(1, 0), (1, 4), (4, 0), (3, 2)])
@pytest.mark.parametrize("depot", ["centre", "per-robot"])
def test_valid_solution(turns, samples, depot):
    inst = generate(40, 4, seed=1, depot=depot)
    sol = allocate(_net(), inst, turns=turns, samples=samples, seed=0, router=ROUTER)
    sol.validate()
    assert len(sol.routes) == 4
    assert sol.makespan() >= inst.lower_bound() - 1e-9
    # the makespan recomputed from the routes equals the batched routing of the greedy lengths
    if turns == 1 and samples == 0:
        plain = allocate(_net(), inst, turns=1, router=ROUTER, load_rounds=0)
        lengths = greedy_lengths(
            _net(), inst.tasks[None], inst.robot_starts[None], inst.robot_depots[None], ROUTER
        )
        assert plain.makespan() == pytest.approx(lengths.max())


def test_more_decodes_never_worse_than_greedy():
    inst = generate(60, 5, seed=2)
    net = _net()
    greedy = allocate(net, inst, turns=1, router=ROUTER)
    for turns, samples in ((1, 16), (4, 0), (8, 0), (4, 4)):
        best = allocate(net, inst, turns=turns, samples=samples, seed=3, router=ROUTER)
        # the trained anchors' argmax is among the allocations the best is chosen from
        assert best.makespan() <= greedy.makespan() + 1e-12


def test_turns_decode_the_network_under_turned_anchors():
    inst = generate(60, 5, seed=2)
    net = _net()
    tasks, starts, ends = (
        np.repeat(a[None], 4, 0) for a in (inst.tasks, inst.robot_starts, inst.robot_depots)
    )
    shift = torch.from_numpy(turn_shifts(4))
    assert torch.equal(shift, torch.tensor([0.5, 0.75, 0.0, 0.25]))
    with torch.inference_mode():
        u = net.scores(build_graph(starts, ends, tasks), shift)
        alone = [
            net.scores(build_graph(starts[:1], ends[:1], tasks[:1]), shift[t : t + 1])
            for t in range(4)
        ]
    # each turn is the network's own scores under that shift, and the turns differ
    assert all(torch.allclose(u[t], alone[t][0], atol=1e-5) for t in range(4))
    assert not torch.equal(u[0].argmax(-1), u[2].argmax(-1))
    sol = allocate(net, inst, turns=4, load_rounds=0, router=ROUTER)
    lengths, _ = route_allocation(ROUTER, tasks, u.argmax(-1).numpy(), starts, ends)
    assert sol.makespan() == pytest.approx(lengths.max(1).min())


def test_same_seed_same_result():
    inst = generate(50, 3, seed=4, depot="per-robot")
    net = _net()
    a = allocate(net, inst, turns=2, samples=8, seed=7, router=ROUTER)
    b = allocate(net, inst, turns=2, samples=8, seed=7, router=ROUTER)
    assert all(np.array_equal(x, y) for x, y in zip(a.routes, b.routes, strict=True))


def test_one_robot_and_empty():
    inst = generate(10, 1, seed=0)
    allocate(_net("paper"), inst, router=ROUTER).validate()
    from halo_vrp import Instance

    empty = Instance(np.zeros((0, 2)), np.full((1, 2), 0.5), 3)
    sol = allocate(_net(), empty, router=ROUTER)
    assert sol.makespan() == 0


def test_bad_decode():
    for bad in (dict(turns=0), dict(samples=-1), dict(load_rounds=-1)):
        with pytest.raises(HaloError):
            allocate(_net(), generate(5, 2), **bad)


def _graph(seed=11, b=4, m=5, n=60):
    gen = torch.Generator().manual_seed(seed)
    depot = torch.full((b, m, 2), 0.3)
    return build_graph(depot, depot, torch.rand(b, n, 2, generator=gen))


def _estimated_longest(g, logp):
    """The hull estimate of the longest route of the argmax allocation of each graph, (B,)."""
    assign = logp.argmax(-1).numpy()
    out = []
    for b in range(len(assign)):
        load = np.empty(g.robot_xy.shape[1])
        xy = (t[b].double().numpy() for t in (g.task_xy, g.robot_xy, g.depot_xy))
        hull_load(assign[b], *xy, np.ones(assign.shape[1], bool), load)
        out.append(load.max())
    return np.array(out)


def test_load_feedback_keeps_the_best_estimated_allocation():
    net, g = _net(), _graph()
    with torch.inference_mode():
        u = net.scores(g)
        plain = masked_log_softmax(u, g)
        view = g.task_robot.transpose(1, 2)
        xy = (g.task_xy, g.robot_xy, g.depot_xy)
        fed = {
            r: masked_log_softmax(load_feedback(u, *xy, view, g.robot_mask, r), g)
            for r in (1, 5, 20)
        }
    assert torch.equal(plain, net(g))
    # round 0 (the network alone) and every shorter schedule are among the allocations the best
    # is chosen from
    for r in (1, 5):
        assert np.all(_estimated_longest(g, fed[20]) <= _estimated_longest(g, fed[r]) + 1e-9)
    assert np.all(_estimated_longest(g, fed[20]) <= _estimated_longest(g, plain) + 1e-9)
    assert _estimated_longest(g, fed[20]).mean() < _estimated_longest(g, plain).mean()
    # prices shift whole robot columns: log P stays a distribution over the robots
    assert torch.allclose(fed[20].exp().sum(-1), torch.ones(4, 60), atol=1e-5)


def test_load_gains_decay():
    gains = load_gains(60)
    assert gains.shape == (60,) and gains[0] == LOAD_PRICE
    assert np.allclose(gains[1:] / gains[:-1], LOAD_DECAY)


def test_samples_follow_the_softmax():
    u = np.log(np.array([[[0.7, 0.2, 0.1], [0.0001, 0.0001, 0.9998]]], np.float32))
    drawn = sample_allocations(u, 20000, np.random.default_rng(0))  # (1, K, 2)
    assert drawn.shape == (1, 20000, 2)
    shares = np.bincount(drawn[0, :, 0], minlength=3) / 20000
    assert np.allclose(shares, [0.7, 0.2, 0.1], atol=0.01)
    assert (drawn[0, :, 1] == 2).mean() > 0.99


def test_log_probs_options():
    inst = generate(30, 4, seed=6)
    args = (inst.tasks[None], inst.robot_starts[None], inst.robot_depots[None])
    net = _net()
    with torch.inference_mode():
        plain = log_probs(net, *args, load_rounds=0)
        assert torch.equal(plain, log_probs(net, *args, load_rounds=0, forward=net))
        assert not torch.equal(log_probs(net, *args), log_probs(net, *args, load_rounds=0))
    with pytest.raises(HaloError, match="non-negative"):
        log_probs(net, *args, load_rounds=-1)
    with pytest.raises(HaloError, match="forward"):
        log_probs(net, *args, forward=net)


def test_default_turns_by_fleet_size():
    net = _net()
    assert decode_name(20, None, 0) == "halo-turns4"
    assert decode_name(21, None, 0) == "halo-greedy"
    assert decode_name(21, 2, 3) == "halo-turns2-samples3"
    assert decode_name(5, 4, 0, anchored=False) == "halo-greedy"  # no anchors to turn
    # one turn above 20 robots: the default decode is the greedy one
    inst = generate(40, 21, seed=1)
    default = allocate(net, inst, router=ROUTER).routes
    greedy = allocate(net, inst, turns=1, router=ROUTER).routes
    assert all(np.array_equal(a, b) for a, b in zip(default, greedy, strict=True))
