import csv

import numpy as np
import pytest
import torch

from halo_vrp.allocator.model import load_network
from halo_vrp.errors import HaloError
from halo_vrp.train import Curriculum, TrainConfig, advantages, reinforce_loss, sample_batch, train

IGNORE = {"wall_s", "instances_per_s"}


def _rows(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k not in IGNORE} for r in csv.DictReader(f)]


def test_baselines():
    cost = torch.tensor([[1.0, 3.0], [10.0, 12.0]])
    assert advantages(cost, "instance").tolist() == [[-1, 1], [-1, 1]]
    assert advantages(cost, "batch").tolist() == [[-5.5, -3.5], [3.5, 5.5]]
    logp = torch.zeros(2, 2, requires_grad=True)
    reinforce_loss(logp, cost, "instance").backward()
    assert logp.grad.tolist() == [[-0.25, 0.25], [-0.25, 0.25]]
    with pytest.raises(HaloError):
        advantages(cost[:, :1], "instance")
    with pytest.raises(HaloError):
        advantages(cost, "critic")


def test_curriculum_schedule():
    import numpy as np

    cur = Curriculum(ramp_steps=100)
    assert cur.multi_share(0) == 0 and cur.multi_share(100) == 0.5 == cur.multi_share(500)
    assert cur.spread(0) == pytest.approx(0.01) and cur.spread(100) == 1.0
    rng = np.random.default_rng(0)
    tasks, starts, ends = sample_batch(rng, 400, 10, 3, cur, 0)
    assert np.abs(starts - 0.5).max() <= 0.005 and (starts == ends).all()
    _, starts, _ = sample_batch(rng, 400, 10, 3, cur, 100)
    multi = np.abs(starts - starts[:, :1]).max(axis=(1, 2)) > 0
    assert 0.4 < multi.mean() < 0.6
    assert np.abs(starts[~multi] - 0.5).max() <= 0.005


def test_quick_run_and_exact_resume(tmp_path):
    cfg = TrainConfig.quick("default")
    full = train(cfg, tmp_path / "full")
    killed = tmp_path / "killed"
    train(cfg, killed, stop_after=10)
    resumed = train(cfg, killed, resume=True)
    a, b = load_network(full), load_network(resumed)
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(va, vb)
    rows = _rows(tmp_path / "full" / "log.csv")
    assert len(rows) == cfg.steps // cfg.val_every
    assert rows == _rows(killed / "log.csv")
    assert (tmp_path / "full" / "best.pt").is_file()


def test_same_seed_same_curve(tmp_path):
    cfg = TrainConfig.quick("paper", steps=10)
    train(cfg, tmp_path / "a")
    train(cfg, tmp_path / "b")
    assert _rows(tmp_path / "a" / "log.csv") == _rows(tmp_path / "b" / "log.csv")


def test_resume_checks(tmp_path):
    cfg = TrainConfig.quick(steps=10)
    with pytest.raises(HaloError, match="nothing to resume"):
        train(cfg, tmp_path, resume=True)
    train(cfg, tmp_path, stop_after=5)
    with pytest.raises(HaloError, match="differs"):
        train(TrainConfig.quick(steps=10, lr=1e-2), tmp_path, resume=True)


def test_cli_baselines_and_recipes_are_the_trainers():
    from halo_vrp.cli import TRAIN_BASELINES, TRAIN_RECIPES
    from halo_vrp.train import RECIPES
    from halo_vrp.train.reinforce import BASELINES

    assert TRAIN_BASELINES == BASELINES
    assert TRAIN_RECIPES == tuple(RECIPES)


def test_recipes_are_the_shipped_training_runs():
    default = TrainConfig.named("default")
    assert (default.steps, default.robots_choices, default.single_random) == (28000, (5, 10), 0.5)
    assert (default.lr, default.lr_final_fraction, default.baseline) == (1e-3, 0.1, "instance")
    paper = TrainConfig.named("paper")
    assert (paper.batch_size * paper.samples, paper.lr, paper.baseline) == (512, 1e-4, "batch")
    assert TrainConfig.named("online").init == "online-base"
    assert TrainConfig.named("default", steps=5).steps == 5
    with pytest.raises(HaloError, match="recipe"):
        TrainConfig.named("huge")


def test_init_from_a_recipe_trains_it_first(tmp_path, monkeypatch):
    from halo_vrp.train import RECIPES

    # the quick online recipe starts from a quick base run, trained into OUT/online-base first
    first = TrainConfig.quick("online-base", steps=5, val_every=5, ckpt_every=5)
    monkeypatch.setitem(RECIPES, "online-base", first)
    cfg = TrainConfig.quick("online", steps=5, val_every=5, ckpt_every=5, init="online-base")
    train(cfg, tmp_path)
    assert (tmp_path / "online-base" / "best.pt").is_file()
    assert (tmp_path / "final.pt").is_file()
    with pytest.raises(HaloError, match="not a 'default' network"):
        train(TrainConfig.quick("default", init=str(tmp_path / "final.pt")), tmp_path / "x")


def test_config_validation():
    with pytest.raises(HaloError):
        TrainConfig(model="huge")
    with pytest.raises(HaloError):
        TrainConfig(baseline="critic")
    with pytest.raises(HaloError):
        TrainConfig(samples=1)
    with pytest.raises(HaloError):
        TrainConfig(val_every=100, ckpt_every=150)
    assert TrainConfig(**{"steps": 5, "lr": 1e-3}).steps == 5


def test_curriculum_single_random_depots():
    import numpy as np

    cur = Curriculum(ramp_steps=100, single_random=0.4)
    # the default (0) draws exactly the batches of the plain curriculum
    a = sample_batch(np.random.default_rng(7), 32, 10, 3, Curriculum(ramp_steps=100), 60)
    b = sample_batch(
        np.random.default_rng(7), 32, 10, 3, Curriculum(ramp_steps=100, single_random=0.0), 60
    )
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    one = sample_batch(np.random.default_rng(3), 4000, 5, 3, cur, 100)
    two = sample_batch(np.random.default_rng(3), 4000, 5, 3, cur, 100)
    assert all(np.array_equal(x, y) for x, y in zip(one, two, strict=True))  # deterministic
    tasks, starts, ends = one
    assert tasks.shape == (4000, 5, 2) and starts.shape == ends.shape == (4000, 3, 2)
    assert (starts == ends).all() and starts.min() >= 0 and starts.max() <= 1
    single = np.abs(starts - starts[:, :1]).max(axis=(1, 2)) == 0
    centre = np.abs(starts[:, 0] - 0.5).max(axis=1) <= 0.005
    assert 0.45 < single.mean() < 0.55  # final_multi = 0.5 still holds
    random = single & ~centre
    share = random.sum() / single.sum()
    assert 0.36 < share < 0.44  # single_random = 0.4 of the single-depot instances
    depots = starts[random, 0]
    assert 0.45 < depots.mean() < 0.55  # uniform over the whole square
    assert depots.min() < 0.01 and depots.max() > 0.99
    # before the ramp ends the random depots spread like the multi-depot ones
    _, early, _ = sample_batch(np.random.default_rng(3), 4000, 5, 3, cur, 0)
    assert np.abs(early - 0.5).max() <= 0.005


def test_curriculum_fleet_sizes():
    import numpy as np

    cur = Curriculum(ramp_steps=10, fleet_sizes=(2, 5))
    sizes = []
    for step in range(200):
        tasks, starts, ends = sample_batch(np.random.default_rng([0, step]), 3, 7, 4, cur, step)
        again = sample_batch(np.random.default_rng([0, step]), 3, 7, 4, cur, step)
        assert all(np.array_equal(x, y) for x, y in zip((tasks, starts, ends), again, strict=True))
        assert tasks.shape == (3, 7, 2) and starts.shape == ends.shape
        sizes.append(starts.shape[1])
    assert set(sizes) == {2, 5} and 0.4 < np.mean(np.array(sizes) == 5) < 0.6
    _, starts, _ = sample_batch(np.random.default_rng(0), 3, 7, 4, Curriculum(), 5)
    assert starts.shape[1] == 4  # empty: num_robots


def test_curriculum_options_validation():
    for bad in (dict(single_random=-0.1), dict(single_random=1.5)):
        with pytest.raises(HaloError, match="single_random"):
            Curriculum(**bad)
        with pytest.raises(HaloError, match="single_random"):
            TrainConfig(**bad)
    for bad in ((0,), (3, -1), (2.5,), (True,), 5, "ab"):
        with pytest.raises(HaloError, match="fleet sizes"):
            Curriculum(fleet_sizes=bad)
        with pytest.raises(HaloError, match="fleet sizes"):
            TrainConfig(robots_choices=bad)
    cfg = TrainConfig(robots_choices=[5, 10], single_random=0.5)
    assert cfg.robots_choices == (5, 10)  # a JSON list becomes a tuple
    assert cfg.schedule.fleet_sizes == (5, 10) and cfg.schedule.single_random == 0.5
    assert TrainConfig().schedule.fleet_sizes == () and TrainConfig().schedule.single_random == 0


def test_quick_run_with_curriculum_options_resumes_exactly(tmp_path):
    import json

    cfg = TrainConfig.quick(single_random=0.5, robots_choices=(2, 3), steps=10)
    full = train(cfg, tmp_path / "full")
    train(cfg, tmp_path / "killed", stop_after=5)
    resumed = train(cfg, tmp_path / "killed", resume=True)
    a, b = load_network(full), load_network(resumed)
    for va, vb in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(va, vb)
    assert _rows(tmp_path / "full" / "log.csv") == _rows(tmp_path / "killed" / "log.csv")
    saved = json.loads((tmp_path / "full" / "config.json").read_text())
    assert TrainConfig.from_dict(saved) == cfg


def test_local_views_shapes_and_geometry():
    from halo_vrp.train.views import sample_views

    a = sample_views(np.random.default_rng(3), 32, robot_radii=(0.3,))
    b = sample_views(np.random.default_rng(3), 32, robot_radii=(0.3,))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))  # same seed, same views
    tasks, starts, ends = a
    assert tasks.shape[0] == starts.shape[0] == ends.shape[0] == 32
    assert starts.shape == ends.shape and tasks.shape[2] == 2
    for x in a:
        assert x.min() >= 0 and x.max() <= 1
    # robots within 0.3 of the first robot, tasks within 0.45 of it (clipping only moves inward)
    assert np.hypot(*(starts - starts[:, :1]).transpose(2, 0, 1)).max() <= 0.3 + 1e-12
    assert np.hypot(*(tasks - starts[:, :1]).transpose(2, 0, 1)).max() <= 0.45 + 1e-12


def test_quick_run_on_local_views(tmp_path):
    cfg = TrainConfig.quick(instances="local-views", steps=4)
    train(cfg, tmp_path, progress=False)
    assert (tmp_path / "best.pt").is_file()
    with pytest.raises(HaloError):
        TrainConfig.quick(instances="nope")
