import numpy as np
import torch

from halo_vrp.allocator.model import load_network
from halo_vrp.allocator.policy import log_probs
from halo_vrp.allocator.traced import TRACED_MIN_TASKS, traced_log_probs


def _tensors(*arrays):
    return tuple(torch.from_numpy(a.astype(np.float32)) for a in arrays)


def test_traced_log_probs_match_the_eager_network():
    model = load_network("online")
    assert traced_log_probs("online", TRACED_MIN_TASKS - 1) is None
    rng = np.random.default_rng(5)
    for m, n in ((2, TRACED_MIN_TASKS), (3, 5), (4, 9), (9, 40), (4, 333)):
        traced = traced_log_probs("online", n)
        assert traced is not None
        starts, ends, tasks = (rng.random((1, k, 2)) for k in (m, m, n))
        with torch.inference_mode():
            eager = log_probs(model, tasks, starts, ends, load_rounds=0)
            assert torch.equal(traced(*_tensors(starts, ends, tasks)), eager), (m, n)
