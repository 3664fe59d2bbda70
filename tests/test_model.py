import math

import pytest
import torch

from halo_vrp.errors import HaloError
from halo_vrp.graph import build_graph
from halo_vrp.model import (
    HaloNet,
    ModelConfig,
    load_default_model,
    load_model,
    save_model,
    with_load_feedback,
)

NAMES = ["paper", "default"]


def _net(name: str) -> HaloNet:
    torch.manual_seed(0)
    return HaloNet(ModelConfig.named(name)).eval()


def _batch(seed=0, b=2, m=4, n=25):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(b, m, 2, generator=gen), torch.rand(b, n, 2, generator=gen)


@pytest.mark.parametrize("name", NAMES)
def test_probabilities_over_robots_in_view(name):
    robots, tasks = _batch()
    g = build_graph(robots, robots, tasks, tau=0.5, r=0.4)
    logp = _net(name)(g)
    p = logp.exp()
    view = g.task_robot.transpose(1, 2)
    assert torch.all(p[~view] == 0)
    seen = view.any(-1)
    assert torch.allclose(p.sum(-1)[seen], torch.ones(int(seen.sum())), atol=1e-5)
    assert torch.all(p.sum(-1)[~seen] == 0)


@pytest.mark.parametrize("name", NAMES)
def test_task_permutation_equivariance(name):
    robots, tasks = _batch(1)
    net = _net(name)
    perm = torch.randperm(tasks.shape[1], generator=torch.Generator().manual_seed(3))
    a = net(build_graph(robots, robots, tasks))
    b = net(build_graph(robots, robots, tasks[:, perm]))
    assert torch.allclose(a[:, perm], b, atol=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_padding_does_not_change_real_rows(name):
    robots, tasks = _batch(2, b=1, m=3, n=12)
    net = _net(name)
    small = net(build_graph(robots, robots, tasks))
    pad_r = torch.cat([robots, torch.rand(1, 2, 2)], 1)
    pad_t = torch.cat([tasks, torch.rand(1, 5, 2)], 1)
    g = build_graph(
        pad_r, pad_r, pad_t, robot_mask=[[1, 1, 1, 0, 0]], task_mask=[[1] * 12 + [0] * 5]
    )
    big = net(g)
    assert torch.allclose(big[:, :12, :3], small, atol=1e-5)
    assert torch.all(big[:, 12:].exp() == 0) and torch.all(big[:, :, 3:].exp() == 0)


def test_default_breaks_symmetry_at_one_depot():
    _, tasks = _batch(4, b=1, m=5, n=40)
    depot = torch.full((1, 5, 2), 0.5)
    p = _net("default")(build_graph(depot, depot, tasks)).exp()
    assert (p[0] - p[0, :, :1]).abs().max() > 1e-3  # robots differ
    assert _net("paper")(build_graph(depot, depot, tasks)).exp()[0, :, 1:].std(-1).max() < 1e-6


def test_any_fleet_and_task_count():
    net = _net("default")
    for m, n in ((1, 5), (7, 3), (30, 200)):
        robots, tasks = _batch(5, b=1, m=m, n=n)
        assert net(build_graph(robots, robots, tasks)).shape == (1, n, m)


def test_checkpoint_roundtrip_and_mismatch(tmp_path):
    net = _net("default")
    path = save_model(net, tmp_path / "m.pt")
    again = load_model(path)
    robots, tasks = _batch()
    g = build_graph(robots, robots, tasks)
    assert torch.equal(net(g), again(g))

    data = torch.load(path, weights_only=True)
    data["config"]["hidden"] = 32
    torch.save(data, tmp_path / "bad_config.pt")
    with pytest.raises(HaloError, match="does not match"):
        load_model(tmp_path / "bad_config.pt")
    data = torch.load(path, weights_only=True)
    data["version"] = 99
    torch.save(data, tmp_path / "bad_version.pt")
    with pytest.raises(HaloError, match="version"):
        load_model(tmp_path / "bad_version.pt")
    data = torch.load(path, weights_only=True)
    data["state_dict"].pop("w_q.weight")
    torch.save(data, tmp_path / "missing.pt")
    with pytest.raises(HaloError):
        load_model(tmp_path / "missing.pt")
    with pytest.raises(HaloError):
        load_model(tmp_path / "nothing.pt")


def test_config_validation():
    with pytest.raises(HaloError):
        ModelConfig(hidden=30, heads=4)
    with pytest.raises(HaloError):
        ModelConfig(attention="transformer")
    with pytest.raises(HaloError):
        ModelConfig.named("huge")
    with pytest.raises(HaloError):
        ModelConfig(load_rounds=-1)
    with pytest.raises(HaloError):
        ModelConfig(load_price=2.0)
    with pytest.raises(HaloError, match="load_estimate"):
        ModelConfig(load_estimate="exact")
    with pytest.raises(HaloError, match="load_decay"):
        ModelConfig(load_rounds=2, load_decay=0.0)
    with pytest.raises(HaloError, match="load_keep_best"):
        ModelConfig(load_rounds=2, load_keep_best=True)  # the linear rounds have no "best"


def test_shipped_weights_load():
    try:
        net = load_default_model()
    except HaloError:
        pytest.skip("no shipped weights yet")
    assert net.config == ModelConfig.named("default")
    robots, tasks = _batch()
    assert torch.isfinite(net(build_graph(robots, robots, tasks))).all()


def test_prior_alone_is_nearest_anchor():
    from halo_vrp.model import _angle, robot_anchors

    _, tasks = _batch(6, b=2, m=6, n=60)
    depot = torch.full((2, 6, 2), 0.5)
    g = build_graph(depot, depot, tasks)
    torch.manual_seed(0)
    net = HaloNet(ModelConfig(symmetry="mass", prior=1000.0)).eval()
    phi = robot_anchors(g, "mass")
    theta = _angle(g.task_xy - g.robot_xy.mean(1, keepdim=True))
    delta = torch.remainder(theta[:, :, None] - phi[:, None] + math.pi, 2 * math.pi) - math.pi
    # the learned terms (a few logits) only move tasks right at sector borders
    agree = (net(g).argmax(-1) == delta.abs().argmin(-1)).float().mean()
    assert agree > 0.95
    with pytest.raises(HaloError):
        ModelConfig(prior=1.0)  # needs a symmetry breaker


def test_anchor_shift_turns_anchors():
    from halo_vrp.model import robot_anchors

    _, tasks = _batch(7, b=2, m=4, n=40)
    depot = torch.full((2, 4, 2), 0.5)
    g = build_graph(depot, depot, tasks)
    torch.manual_seed(0)
    net = HaloNet(ModelConfig.named("default")).eval()
    half = torch.full((2,), 0.5)
    assert torch.equal(net(g), net(g, half))  # 1/2 is what training uses
    turned = robot_anchors(g, "mass", torch.tensor([0.0, 0.9]))
    base = robot_anchors(g, "mass")
    assert not torch.allclose(turned, base)


def test_cost_anchors_equal_mass_anchors_when_every_task_costs_the_same():
    from halo_vrp.model import robot_anchors

    # 36 tasks evenly on a circle around the depot: equal spacing and radius, so equal weights
    angle = 2 * math.pi * (torch.arange(36) + 0.25) / 36
    tasks = (0.5 + 0.3 * torch.stack([angle.cos(), angle.sin()], -1))[None]
    depot = torch.full((1, 6, 2), 0.5)
    g = build_graph(depot, depot, tasks)
    assert torch.allclose(robot_anchors(g, "cost"), robot_anchors(g, "mass"))


def test_cost_anchors_give_far_tasks_more_robots():
    from halo_vrp.model import robot_anchors

    # half the tasks near the depot (left), half far from it (right): a robot's sector on the
    # far side should hold fewer tasks, so more anchors point there than with equal counts
    gen = torch.Generator().manual_seed(3)
    near = 0.5 + torch.stack(
        [-0.05 - 0.05 * torch.rand(50, generator=gen), 0.1 * (torch.rand(50, generator=gen) - 0.5)],
        -1,
    )
    far = 0.5 + torch.stack(
        [0.35 + 0.1 * torch.rand(50, generator=gen), 0.1 * (torch.rand(50, generator=gen) - 0.5)],
        -1,
    )
    tasks = torch.cat([near, far])[None]
    depot = torch.full((1, 8, 2), 0.5)
    g = build_graph(depot, depot, tasks)

    def towards_far(mode):
        phi = robot_anchors(g, mode)
        return int((torch.cos(phi) > 0).sum())

    assert towards_far("cost") > towards_far("mass")
    phi = robot_anchors(g, "cost")
    assert phi.shape == (1, 8) and torch.isfinite(phi).all()


def _plain_default() -> HaloNet:
    """The default network without load feedback (how it is trained)."""
    from dataclasses import replace

    torch.manual_seed(0)
    plain = {
        "load_rounds": 0,
        "load_price": 0.0,
        "load_estimate": "linear",
        "load_decay": 1.0,
        "load_keep_best": False,
    }
    cfg = replace(ModelConfig.named("default"), **plain)
    return HaloNet(cfg).eval()


def test_load_rounds_start_as_the_network_without_them():
    net = _plain_default()
    fed = with_load_feedback(net, 2, 0.0)
    robots, tasks = _batch(6, m=5, n=30)
    g = build_graph(robots, robots, tasks, tau=0.6, r=0.5)  # local views: some tasks unseen
    assert torch.equal(net(g), fed(g))
    assert torch.equal(with_load_feedback(fed, 0, 0.0)(g), net(g))  # and back
    own = with_load_feedback(net, 3, 0.0, 0.8, "own-set")
    assert torch.equal(net(g), own(g))
    assert torch.equal(with_load_feedback(own, 0, 0.0)(g), net(g))
    assert with_load_feedback(own, 0, 0.0).config == net.config
    hull = with_load_feedback(net, 4, 0.0, 0.9, "hull", keep_best=True)
    assert torch.equal(net(g), hull(g))
    assert with_load_feedback(hull, 0, 0.0).config == net.config
    with torch.no_grad():
        fed.prices[0][2].weight.normal_(generator=torch.Generator().manual_seed(0))
    p = fed(g).exp()
    assert not torch.allclose(p, net(g).exp())
    view = g.task_robot.transpose(1, 2)
    seen = view.any(-1)
    assert torch.all(p[~view] == 0)
    assert torch.allclose(p.sum(-1)[seen], torch.ones(int(seen.sum())), atol=1e-5)


def test_load_price_moves_tasks_off_the_most_loaded_robot():
    from halo_vrp.model import _spacing

    net = _plain_default()
    fed = with_load_feedback(net, 1, 1.0)  # price = L_i / mean L - 1
    depot = torch.full((2, 4, 2), 0.5)
    _, tasks = _batch(7, b=2, m=4, n=40)
    g = build_graph(depot, depot, tasks)
    dist = (g.task_xy[:, :, None] - g.robot_xy[:, None]).norm(dim=-1)
    cost = _spacing(g)[..., None] + 2 * (4 / 40) * dist

    def loads(model):
        return (model(g).exp() * cost).sum(1)  # (B, M)

    before, after = loads(net), loads(fed)
    top = before.argmax(1, keepdim=True)
    assert torch.all(after.gather(1, top) < before.gather(1, top))
    assert torch.all(after.max(1).values < before.max(1).values)


def test_own_set_spacing_and_load_on_a_line():
    import numpy as np

    from halo_vrp.load_rounds import own_set_load, own_set_spacing

    x = np.array([0.0, 1, 3, 10])  # four tasks on a line, robots at 0
    order = np.argsort(np.abs(x[:, None] - x[None]), axis=1)[:, 1:]  # nearest first, not self
    nbr_d = np.abs(x[:, None] - x[order])
    assign = np.array([0, 0, 1, 0])
    seen = np.array([True, True, True, True])
    out = np.empty(4)
    own_set_spacing(assign, order, nbr_d, seen, out)
    # task 0: its robot's nearest tasks are 1 and 10 away; task 2 has no mate on its robot: its
    # farthest neighbour (7) counts twice
    assert out.tolist() == pytest.approx([5.5, 5.0, 7.0, 9.5])
    load = np.empty(2)
    own_set_load(assign, order, nbr_d, np.abs(x)[:, None].repeat(2, 1), seen, load)
    assert load.tolist() == pytest.approx([5.5 + 5.0 + 9.5 + 0.73 * 2 * 10, 7.0 + 0.73 * 2 * 3])
    seen[3] = False  # an unseen task counts nowhere
    own_set_spacing(assign, order, nbr_d, seen, out)
    assert out[3] == 0 and out[0] == pytest.approx(5.5)


def test_own_set_price_evens_the_hard_loads():
    import numpy as np

    from halo_vrp.load_rounds import own_set_load
    from halo_vrp.model import _task_neighbours

    net = _plain_default()
    fed = with_load_feedback(net, 12, 4.0, 0.8, "own-set")
    assert len(fed.prices) == 0 and fed.price_gain.shape == (12,)
    depot = torch.full((4, 5, 2), 0.3)
    _, tasks = _batch(9, b=4, m=5, n=60)
    g = build_graph(depot, depot, tasks)
    d, idx = (t.numpy() for t in _task_neighbours(g, 16))
    dist = (g.task_xy[:, :, None] - g.robot_xy[:, None]).norm(dim=-1).numpy()

    def spread(model):  # longest over mean estimated load of the greedy allocation, per graph
        assign = model(g).argmax(-1).numpy()
        out = []
        for b in range(4):
            load = np.empty(5)
            own_set_load(assign[b], idx[b], d[b].astype(float), dist[b], np.ones(60, bool), load)
            out.append(load.max() / load.mean())
        return np.mean(out)

    assert spread(fed) < spread(net)
    logp = fed(g)  # the gains are learnable: log P depends on them
    logp[:, :, 0][torch.isfinite(logp[:, :, 0])].sum().backward()
    assert fed.price_gain.grad is not None and fed.price_gain.grad.abs().sum() > 0


def test_hull_area_and_perimeter():
    import numpy as np

    from halo_vrp.load_rounds import hull_area_perimeter

    # the unit square's corners, a point inside, one on an edge, a corner twice; equal x values
    xs = np.array([0.0, 1, 1, 0, 0.5, 1, 0])
    ys = np.array([0.0, 0, 1, 1, 0.5, 0.3, 0])
    assert hull_area_perimeter(xs, ys) == pytest.approx((1.0, 4.0))
    # collinear: no area, there and back
    assert hull_area_perimeter(np.array([0.0, 2, 5]), np.array([1.0, 1, 1])) == pytest.approx(
        (0.0, 10.0)
    )
    assert hull_area_perimeter(np.array([3.0]), np.array([4.0])) == (0.0, 0.0)


def test_hull_load_by_hand():
    import numpy as np

    from halo_vrp.load_rounds import HULL_BHH, hull_load

    tasks = np.array([[1.0, 0], [1, 1], [0, 1], [3, 0], [9, 9]])
    robots = np.array([[0.0, 0], [2, 0]])
    depots = np.array([[0.0, 0], [4, 0]])
    assign = np.array([0, 0, 0, 1, 1])
    seen = np.array([True, True, True, True, False])  # task 4 is nobody's to count
    load = np.empty(2)
    hull_load(assign, tasks, robots, depots, seen, load)
    # robot 0: the unit square (area 1, perimeter 4) with 3 tasks; robot 1: from (2, 0) through
    # (3, 0) to its depot at (4, 0), a segment whose hull perimeter is 2 there and 2 back (the
    # estimate is of a closed route; offline, where robots start at their depots, it is one)
    assert load.tolist() == pytest.approx([np.sqrt(4**2 + HULL_BHH**2 * 3 * 1), 4.0])


def test_hull_rounds_keep_the_best_estimated_allocation():
    import numpy as np

    from halo_vrp.load_rounds import hull_load

    net = _plain_default()
    depot = torch.full((4, 5, 2), 0.3)
    _, tasks = _batch(11, b=4, m=5, n=60)
    g = build_graph(depot, depot, tasks)

    def longest(model):  # estimated longest route of the greedy allocation, per graph
        assign = model(g).argmax(-1).numpy()
        out = []
        for b in range(4):
            load = np.empty(5)
            xy = (t[b].double().numpy() for t in (g.task_xy, g.robot_xy, g.depot_xy))
            hull_load(assign[b], *xy, np.ones(60, bool), load)
            out.append(load.max())
        return np.array(out)

    best = with_load_feedback(net, 20, 4.0, 0.9, "hull", keep_best=True)
    last = with_load_feedback(net, 20, 4.0, 0.9, "hull")
    assert len(best.prices) == 0 and best.price_gain.shape == (20,)
    # the plain allocation (round 0) and the last one are among those the best is chosen from
    assert np.all(longest(best) <= longest(net) + 1e-9)
    assert np.all(longest(best) <= longest(last) + 1e-9)
    assert longest(best).mean() < longest(net).mean()
    logp = best(g)  # the gains of the rounds before the best one get gradients
    logp[:, :, 0][torch.isfinite(logp[:, :, 0])].sum().backward()
    assert best.price_gain.grad is not None and best.price_gain.grad.abs().sum() > 0


def test_shipped_default_is_its_trained_network_with_load_feedback_added():
    net = load_default_model()
    cfg = ModelConfig.named("default")
    assert net.config == cfg
    plain = with_load_feedback(net, 0, 0.0)
    rounds = (cfg.load_rounds, cfg.load_price, cfg.load_decay, cfg.load_estimate)
    rebuilt = with_load_feedback(plain, *rounds, cfg.load_keep_best)
    robots, tasks = _batch(8, m=5, n=40)
    g = build_graph(robots, robots, tasks)
    assert torch.equal(net(g), rebuilt(g))
