import pytest
import torch

from halo_vrp.allocator.graph import build_graph
from halo_vrp.allocator.model import (
    HaloNet,
    ModelConfig,
    load_network,
    save_model,
    training_record,
)
from halo_vrp.errors import HaloError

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
    # padding: robot 3 of graph 0 and the last 5 tasks of graph 1 are not real
    rmask = torch.tensor([[1, 1, 1, 0], [1, 1, 1, 1]], dtype=torch.bool)
    tmask = torch.ones(2, 25, dtype=torch.bool)
    tmask[1, 20:] = False
    g = build_graph(robots, robots, tasks, robot_mask=rmask, task_mask=tmask)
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
    again = load_network(path)
    robots, tasks = _batch()
    g = build_graph(robots, robots, tasks)
    assert torch.equal(net(g), again(g))

    data = torch.load(path, weights_only=True)
    data["config"]["hidden"] = 32
    torch.save(data, tmp_path / "bad_config.pt")
    with pytest.raises(HaloError, match="does not match"):
        load_network(tmp_path / "bad_config.pt")
    data = torch.load(path, weights_only=True)
    data["version"] = 99
    torch.save(data, tmp_path / "bad_version.pt")
    with pytest.raises(HaloError, match="version"):
        load_network(tmp_path / "bad_version.pt")
    data = torch.load(path, weights_only=True)
    data["state_dict"].pop("w_q.weight")
    torch.save(data, tmp_path / "missing.pt")
    with pytest.raises(HaloError):
        load_network(tmp_path / "missing.pt")
    with pytest.raises(HaloError):
        load_network(tmp_path / "nothing.pt")


def test_config_validation():
    with pytest.raises(HaloError):
        ModelConfig(hidden=30, heads=4)
    with pytest.raises(HaloError):
        ModelConfig(attention="transformer")
    with pytest.raises(HaloError):
        ModelConfig.named("huge")


def test_shipped_weights_load():
    net = load_network("default")
    assert net.config == ModelConfig.named("default")
    robots, tasks = _batch()
    assert torch.isfinite(net(build_graph(robots, robots, tasks))).all()


def test_checkpoint_records_its_training_configuration(tmp_path):
    path = save_model(_net("paper"), tmp_path / "m.pt", {"steps": 7, "model": "paper"})
    assert training_record(path) == {"steps": 7, "model": "paper"}
    assert training_record(save_model(_net("paper"), tmp_path / "n.pt")) == {}


@pytest.mark.parametrize("name", ["default", "paper", "online"])
def test_shipped_weights_record_the_recipe_that_makes_them(name):
    from dataclasses import asdict
    from importlib import resources

    from halo_vrp.train import TrainConfig

    with resources.as_file(
        resources.files("halo_vrp.allocator") / "weights" / f"{name}.pt"
    ) as path:
        assert training_record(path) == asdict(TrainConfig.named(name))
    assert load_network(name).config == ModelConfig.named(name)


def test_a_network_loads_once_per_file_version(tmp_path):
    path = save_model(_net("paper"), tmp_path / "m.pt")
    first = load_network(path)
    assert load_network(path) is first  # shared: a solve's clock never pays for loading
    save_model(_net("default"), path)  # the file rewritten: its new network
    assert load_network(path).config == ModelConfig.named("default")
