import matplotlib.pyplot as plt
import numpy as np
import pytest

from halo_vrp import HaloError, Solution, generate
from halo_vrp.plotting import plot_solution, plot_training, save_solution_plot


def test_plot_solution_draws_every_used_route(tmp_path):
    inst = generate(12, 3, seed=0)
    sol = Solution(inst, [np.arange(0, 6), np.arange(6, 12), []])
    ax = plot_solution(sol)
    assert len(ax.lines) == 2  # the empty route is not drawn
    np.testing.assert_allclose(ax.lines[0].get_xydata()[1:-1], inst.tasks[:6])
    plt.close("all")
    save_solution_plot(sol, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 0


def test_plot_training_reads_log(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("step,train_makespan,val_centre,val_multi\n0,3.0,2.5,2.0\n100,2.0,1.9,1.5\n")
    ax = plot_training(log)
    assert [line.get_ydata().tolist() for line in ax.lines] == [[3.0, 2.0], [2.5, 1.9], [2.0, 1.5]]
    plt.close("all")
    with pytest.raises(HaloError, match="no training log"):
        plot_training(tmp_path / "missing.csv")
