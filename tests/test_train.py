import csv

import pytest
import torch

from halo_vrp.errors import HaloError
from halo_vrp.model import load_model
from halo_vrp.train import Curriculum, TrainConfig, advantages, reinforce_loss, sample_batch, train

IGNORE = {"wall_s", "instances_per_s"}


def _rows(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k not in IGNORE} for r in csv.DictReader(f)]


def test_baselines():
    cost = torch.tensor([[1.0, 3.0], [10.0, 12.0]])
    assert advantages(cost, "instance").tolist() == [[-1, 1], [-1, 1]]
    assert advantages(cost, "batch").tolist() == [[-5.5, -3.5], [3.5, 5.5]]
    assert advantages(cost, "instance", normalise=True).std().item() == pytest.approx(1.0)
    logp = torch.zeros(2, 2, requires_grad=True)
    reinforce_loss(logp, cost, "instance").backward()
    assert logp.grad.tolist() == [[-0.25, 0.25], [-0.25, 0.25]]
    with pytest.raises(HaloError):
        advantages(cost[:, :1], "instance")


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
    cfg = TrainConfig.quick(model="default")
    full = train(cfg, tmp_path / "full")
    killed = tmp_path / "killed"
    train(cfg, killed, stop_after=10)
    resumed = train(cfg, killed, resume=True)
    a, b = load_model(full), load_model(resumed)
    for (ka, va), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert ka == kb and torch.equal(va, vb)
    rows = _rows(tmp_path / "full" / "log.csv")
    assert len(rows) == cfg.steps // cfg.val_every
    assert rows == _rows(killed / "log.csv")
    assert (tmp_path / "full" / "best.pt").is_file()


def test_same_seed_same_curve(tmp_path):
    cfg = TrainConfig.quick(model="paper", baseline="batch", steps=10)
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


def test_robot_credit_pushes_tasks_off_long_robots():
    from halo_vrp.train.reinforce import robot_credit_loss

    task_logp = torch.zeros(1, 1, 3, requires_grad=True)
    assign = torch.tensor([[[0, 0, 1]]])
    lengths = torch.tensor([[[3.0, 1.0]]])  # robot 0 is long
    robot_credit_loss(task_logp, assign, lengths).backward()
    g = task_logp.grad[0, 0]
    assert g[0] > 0 and g[1] > 0 and g[2] < 0  # descent lowers log p of tasks on robot 0
