import subprocess
import sys

import numpy as np
import pytest

from halo_vrp import generate, solve
from halo_vrp.allocator.decode import turn_shifts
from halo_vrp.allocator.exported import exported_network, sha256
from halo_vrp.allocator.method import exported_for
from halo_vrp.allocator.model import SHIPPED, load_network
from halo_vrp.allocator.policy import allocate, torch_scores


@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_network_has_a_current_export(name):
    from importlib import resources

    net = exported_network(name)
    assert net is not None
    source = resources.files("halo_vrp.allocator") / "weights" / f"{name}.pt"
    # a retrained .pt without a new export fails here: python -m halo_vrp.allocator.exported
    assert net.source_sha256 == sha256(source)
    assert net.symmetry == load_network(name).config.symmetry


@pytest.mark.parametrize("name", SHIPPED)
def test_export_scores_match_the_torch_network(name):
    net, torch_net = exported_network(name), torch_scores(load_network(name))
    rng = np.random.default_rng(3)
    for m, n, turns in ((1, net.min_tasks, 1), (2, net.min_tasks, 4), (5, 100, 4), (23, 250, 1)):
        starts, ends, tasks = (rng.random((1, k, 2)).astype(np.float32) * 9 for k in (m, m, n))
        shift = turn_shifts(turns)
        ours, ref = net.scores(starts, ends, tasks, shift), torch_net(starts, ends, tasks, shift)
        t = turns if net.symmetry != "none" else 1  # no anchors: one set of scores
        assert ours.shape == ref.shape == (t, n, m)
        np.testing.assert_allclose(ours, ref, rtol=1e-4, atol=1e-4 * np.abs(ref).max())
        assert np.array_equal(ours.argmax(-1), ref.argmax(-1)), (m, n)


def test_solve_decodes_with_the_export_and_small_instances_in_torch():
    big, small = generate(60, 4, seed=2), generate(5, 2, seed=2)
    assert exported_for(big.num_tasks, "default") is not None
    assert exported_for(small.num_tasks, "default") is None  # fewer tasks than the export holds
    for inst in (big, small):
        result = solve(inst, "halo")
        sol = result.solution
        sol.validate()
        # the same decode with the torch network: the same allocation here
        ref = allocate(load_network("default"), inst)
        assert sol.makespan() == pytest.approx(ref.makespan(), rel=1e-12)
        assert result.method == "halo-turns4"


def test_a_halo_solve_does_not_import_torch():
    code = (
        "import sys; from halo_vrp import generate, solve; "
        "solve(generate(40, 3, seed=1), 'halo'); print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_checkpoint_runs_in_torch(tmp_path):
    from halo_vrp.allocator.model import save_model

    path = save_model(load_network("default"), tmp_path / "mine.pt")
    assert exported_network(str(path)) is None
    sol = solve(generate(30, 3, seed=0), "halo", model=str(path)).solution
    same = solve(generate(30, 3, seed=0), "halo").solution
    assert sol.makespan() == pytest.approx(same.makespan())
