from dataclasses import replace

import numpy as np
import pytest

from halo_vrp.online import HaloOnline, OwnRoute, RobotView, SimConfig, get_policy, simulate


def _view(**kw) -> RobotView:
    rng = np.random.default_rng(0)
    base = dict(
        time=0.0,
        robot=0,
        position=np.array([0.5, 0.5]),
        depot=np.array([0.2, 0.2]),
        task_ids=np.arange(10, 22),
        task_positions=rng.random((12, 2)),
        obs_radius=0.3,
        comm_radius=0.05,
    )
    base.update(kw)
    return RobotView(**base)


def test_alone_halo_is_own_route():
    view = _view()
    assert np.array_equal(HaloOnline().plan(view), OwnRoute().plan(view))


def test_share_splits_with_neighbours():
    view = _view(
        neighbour_ids=np.array([3]),
        neighbour_positions=np.array([[0.52, 0.5]]),
        neighbour_depots=np.array([[0.9, 0.9]]),
        neighbour_plans=(np.zeros(0, np.int64),),
        neighbour_links=np.zeros((1, 1), bool),
    )
    mine = HaloOnline(idle_help=False).plan(view)
    assert len(np.unique(mine)) == len(mine) and set(mine) <= set(view.task_ids)
    assert 0 < len(mine) < len(view.task_ids)  # the neighbour is predicted to take a share


def test_silent_robot_nearer_to_a_task_takes_it():
    tasks = np.array([[0.45, 0.5], [0.7, 0.5], [0.1, 0.9]])
    view = _view(
        task_ids=np.array([4, 5, 6]),
        task_positions=tasks,
        silent_positions=np.array([[0.72, 0.5]]),
        silent_depots=np.array([[0.9, 0.9]]),
    )
    # task 5 is nearer to the silent robot, which sees it: the ego leaves it
    assert set(HaloOnline().plan(view)) == {4, 6}
    # out of its sight (r = 0.01) the ego cannot count on it
    assert set(HaloOnline().plan(replace(view, obs_radius=0.01))) == {4, 5, 6}
    # without silent nodes the ego takes everything
    assert set(HaloOnline(silent=False).plan(view)) == {4, 5, 6}


@pytest.mark.parametrize("name", ["halo", "halo-radio"])
@pytest.mark.parametrize("hidden", [0.0, 0.5])
def test_halo_online_completes_every_task(name, hidden):
    cfg = SimConfig(5, 30, hidden=hidden, comm_radius=0.3, seed=3)
    r = simulate(cfg, get_policy(name))
    assert r.complete and r.tasks_completed == 30
    assert r.makespan >= r.completion_time > 0


def test_halo_online_same_seed_same_result():
    cfg = SimConfig(5, 30, comm_radius=0.3, message_loss=0.3, crash_fraction=0.2, seed=4)
    a, b = simulate(cfg, "halo").to_dict(), simulate(cfg, "halo").to_dict()
    for d in (a, b):
        d.pop("replan_ms_mean"), d.pop("replan_ms_p95")
    assert a == b and a["tasks_completed"] == 30
