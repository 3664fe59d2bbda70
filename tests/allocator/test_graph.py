import pytest
import torch

from halo_vrp.allocator.graph import build_graph
from halo_vrp.errors import HaloError

# Two robots on the x axis, three tasks; hand-checked distances:
# robot 0 (0,0) -> tasks 1, 2, 4; robot 1 (3,0) -> tasks 2, 1, 5; robots 3 apart.
ROBOTS = torch.tensor([[[0.0, 0.0], [3.0, 0.0]]])
TASKS = torch.tensor([[[1.0, 0.0], [2.0, 0.0], [0.0, 4.0]]])


def test_knn_edges():
    g = build_graph(ROBOTS, ROBOTS, TASKS, k=1)
    # task j receives from its nearest task: 0 <- 1, 1 <- 0, 2 <- 0 (sqrt 17 < sqrt 20)
    assert g.task_task[0].int().tolist() == [[0, 1, 0], [1, 0, 0], [1, 0, 0]]
    g = build_graph(ROBOTS, ROBOTS, TASKS, k=8)  # k capped at n - 1, no self loops
    assert g.task_task[0].sum(1).tolist() == [2, 2, 2]
    assert not g.task_task[0].diagonal().any()


def test_rho():
    # Offline: robot 0 is nearest for tasks 0 and 2, robot 1 for task 1.
    g = build_graph(ROBOTS, ROBOTS, TASKS)
    assert g.rho[0].tolist() == pytest.approx([2 / 3, 1 / 3])
    # Robots at one depot share every task.
    same = torch.zeros(1, 4, 2)
    g = build_graph(same, same, TASKS)
    assert g.rho[0].tolist() == pytest.approx([0.25] * 4)


def test_complete_and_normalised():
    torch.manual_seed(0)
    robots, tasks = torch.rand(2, 5, 2) * 7 + 3, torch.rand(2, 30, 2) * 7 + 3
    g = build_graph(robots, robots, tasks)
    assert g.robot_robot.sum().item() == 2 * 5 * 4
    assert g.task_robot.all()
    pts = torch.cat([g.robot_xy, g.task_xy], 1)
    assert pts.min().item() >= 0 and pts.max().item() <= 1 + 1e-6
    assert torch.allclose((pts.amax(1) - pts.amin(1)).amax(1), torch.ones(2))
    assert torch.allclose(g.robot_xy * g.scale[:, None, None] + g.offset[:, None], robots)


def test_padding_masks():
    g = build_graph(ROBOTS, ROBOTS, TASKS, robot_mask=[[True, False]], task_mask=[[1, 1, 0]])
    assert not g.robot_robot.any()
    assert g.task_robot[0].tolist() == [[True, True, False], [False, False, False]]
    assert g.task_task[0].int().tolist() == [[0, 1, 0], [1, 0, 0], [0, 0, 0]]
    assert g.rho[0].tolist() == pytest.approx([1.0, 0.0])


def test_bad_shapes():
    with pytest.raises(HaloError):
        build_graph(ROBOTS[0], ROBOTS, TASKS)
    with pytest.raises(HaloError):
        build_graph(ROBOTS, ROBOTS[:, :1], TASKS)
