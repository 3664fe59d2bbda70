import math

import pytest
import torch

from halo_vrp.allocator.graph import build_graph
from halo_vrp.allocator.model import HaloNet, ModelConfig
from halo_vrp.errors import HaloError


def _net(name: str) -> HaloNet:
    torch.manual_seed(0)
    return HaloNet(ModelConfig.named(name)).eval()


def _batch(seed=0, b=2, m=4, n=25):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(b, m, 2, generator=gen), torch.rand(b, n, 2, generator=gen)


def test_prior_alone_is_nearest_anchor():
    from halo_vrp.allocator.anchors import angle, robot_anchors

    _, tasks = _batch(6, b=2, m=6, n=60)
    depot = torch.full((2, 6, 2), 0.5)
    g = build_graph(depot, depot, tasks)
    torch.manual_seed(0)
    net = HaloNet(ModelConfig(symmetry="mass", prior=1000.0)).eval()
    phi = robot_anchors(g, "mass")
    theta = angle(g.task_xy - g.robot_xy.mean(1, keepdim=True))
    delta = torch.remainder(theta[:, :, None] - phi[:, None] + math.pi, 2 * math.pi) - math.pi
    # the learned terms (a few logits) only move tasks right at sector borders
    agree = (net(g).argmax(-1) == delta.abs().argmin(-1)).float().mean()
    assert agree > 0.95
    with pytest.raises(HaloError):
        ModelConfig(prior=1.0)  # needs a symmetry breaker


def test_anchor_shift_turns_anchors():
    from halo_vrp.allocator.anchors import robot_anchors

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
    from halo_vrp.allocator.anchors import robot_anchors

    # 36 tasks evenly on a circle around the depot: equal spacing and radius, so equal weights
    angle = 2 * math.pi * (torch.arange(36) + 0.25) / 36
    tasks = (0.5 + 0.3 * torch.stack([angle.cos(), angle.sin()], -1))[None]
    depot = torch.full((1, 6, 2), 0.5)
    g = build_graph(depot, depot, tasks)
    assert torch.allclose(robot_anchors(g, "cost"), robot_anchors(g, "mass"))


def test_cost_anchors_give_far_tasks_more_robots():
    from halo_vrp.allocator.anchors import robot_anchors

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
