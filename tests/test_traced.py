import numpy as np
import torch

from halo_vrp.graph import build_graph
from halo_vrp.policy import log_probs, turn_shifts
from halo_vrp.traced import TRACED_MIN_TASKS, shipped_model, traced_log_probs, traced_scores


def _tensors(*arrays):
    return tuple(torch.from_numpy(a.astype(np.float32)) for a in arrays)


def test_traced_log_probs_match_the_eager_network():
    model = shipped_model("online")
    assert traced_log_probs("online", TRACED_MIN_TASKS - 1) is None
    rng = np.random.default_rng(5)
    for m, n in ((2, TRACED_MIN_TASKS), (3, 5), (4, 9), (9, 40), (4, 333)):
        traced = traced_log_probs("online", n)
        assert traced is not None
        starts, ends, tasks = (rng.random((1, k, 2)) for k in (m, m, n))
        with torch.inference_mode():
            eager = log_probs(model, tasks, starts, ends, load_rounds=0)
            assert torch.equal(traced(*_tensors(starts, ends, tasks)), eager), (m, n)


def test_turns_of_one_graph_are_the_network_under_each_turn():
    model = shipped_model("default")
    rng = np.random.default_rng(6)
    for m, n, turns in ((5, 100, 4), (9, 57, 3), (2, 12, 1)):
        starts, ends, tasks = (rng.random((1, k, 2)) for k in (m, m, n))
        shift = turn_shifts(turns)
        with torch.inference_mode():
            turned = model.scores(build_graph(starts, ends, tasks), shift)
            # the same graph copied once per turn: the task side run T times
            copies = (np.repeat(a, turns, 0) for a in (starts, ends, tasks))
            batched = model.scores(build_graph(*copies), shift)
            traced = traced_scores("default", n)(*_tensors(starts, ends, tasks), shift)
        assert turned.shape == (turns, n, m)
        assert torch.equal(turned, batched)
        assert torch.equal(traced, turned)


def test_a_size_solved_again_runs_the_trace_with_the_same_answer(monkeypatch):
    import sys
    from collections import Counter

    import halo_vrp.policy as policy
    from halo_vrp import generate, solve

    calls, original = [], policy.allocate

    def spy(*args, scores=None, **kw):
        calls.append(scores is not None)
        return original(*args, scores=scores, **kw)

    monkeypatch.setattr(policy, "allocate", spy)  # solve imports it at each call
    monkeypatch.setattr(sys.modules["halo_vrp.solve"], "_HALO_SOLVES", Counter())
    inst = generate(37, 3, seed=4)
    first, second = solve(inst, "halo"), solve(inst, "halo")
    assert calls[-2:] == [False, True]  # eager first, then the trace
    assert [r.tolist() for r in first.routes] == [r.tolist() for r in second.routes]
