import csv
import os
import subprocess
import sys

import pytest
import torch
import torch.multiprocessing as tmp

from halo_vrp.allocator.model import load_network
from halo_vrp.cli import main
from halo_vrp.errors import HaloError
from halo_vrp.train import TrainConfig, train
from halo_vrp.train.distributed import Place, current_place, unwrap, wrap

IGNORE = {"wall_s", "instances_per_s"}


def _rows(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k not in IGNORE} for r in csv.DictReader(f)]


def _same_weights(a, b) -> bool:
    sa, sb = load_network(a).state_dict(), load_network(b).state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_world_splits_the_batch_and_seeds_by_rank():
    one, two = Place(), Place(rank=1, size=2)
    assert one.share(16) == 16 and two.share(16) == 8
    assert one.seed(7, 3) == [7, 3]  # the single-process run's own seeding, unchanged
    assert two.seed(7, 3) == [7, 3, 1]
    with pytest.raises(HaloError, match="multiple of the process count"):
        Place(size=3).share(16)
    assert one.from_main(lambda: 5) == 5 and one.mean([1.0, 2.0]) == [1.0, 2.0]
    assert current_place("cpu") == Place()  # no process group: one process
    net = torch.nn.Linear(2, 2)
    assert wrap(net, one) is net and unwrap(net) is net


def test_cuda_without_a_gpu_is_one_error_line(tmp_path, capsys):
    if torch.cuda.is_available():
        pytest.skip("a GPU is visible")
    args = ["train", "--quick", "--device", "cuda", "--output-dir", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("halo: error:") and "cuda" in err[0]


def _forbidden(*args, **kwargs):
    raise AssertionError("a rank other than 0 wrote a file")


def _rank(rank: int, size: int, init: str, out: str) -> None:
    """One rank of a 2-process gloo run: a whole run, and one killed at step 10 then resumed."""
    import torch.distributed as tdist

    from halo_vrp.train import trainer

    if rank:  # only rank 0 writes
        trainer.save_model = trainer._save_state = _forbidden
    tdist.init_process_group("gloo", init_method=init, rank=rank, world_size=size)
    try:
        cfg = TrainConfig.quick("default")
        train(cfg, f"{out}/full", device="cpu")
        train(cfg, f"{out}/killed", stop_after=10, device="cpu")
        train(cfg, f"{out}/killed", resume=True, device="cpu")
    finally:
        tdist.destroy_process_group()


@pytest.mark.slow  # torchrun processes
def test_two_gloo_ranks_checkpoint_and_resume_exactly(tmp_path):
    init = f"file://{tmp_path / 'rendezvous'}"
    tmp.spawn(_rank, args=(2, init, str(tmp_path)), nprocs=2, join=True)
    full, killed = tmp_path / "full", tmp_path / "killed"
    assert _same_weights(full / "final.pt", killed / "final.pt")
    rows = _rows(full / "log.csv")
    assert [r["step"] for r in rows] == ["5", "10", "15", "20"]  # one writer: no row twice
    assert rows == _rows(killed / "log.csv")
    assert rows[-1]["instances"] == "80"  # the global batch: 4 instances a step, 2 per rank
    assert sorted(p.name for p in full.iterdir() if p.name != "tb") == [
        "best.pt",
        "checkpoint.pt",
        "config.json",
        "final.pt",
        "log.csv",
    ]
    # two ranks draw other instances than one process: a different, equally valid run
    single = train(TrainConfig.quick("default"), tmp_path / "single")
    assert not _same_weights(single, full / "final.pt")


@pytest.mark.slow  # torchrun processes
def test_torchrun_runs_the_command_line(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2"]
    cmd += ["--standalone", "-m", "halo_vrp", "train", "--quick", "--steps", "10"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [*cmd, "--output-dir", str(out)], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count("weights:") == 1  # rank 0 alone prints
    assert [r["step"] for r in _rows(out / "log.csv")] == ["5", "10"]
    bad = subprocess.run(
        [*cmd, "--batch-size", "3", "--output-dir", str(tmp_path / "bad")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert bad.returncode != 0
    assert "halo: error: batch_size 3 does not split over 2 processes" in bad.stderr
