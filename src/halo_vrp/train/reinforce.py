"""REINFORCE for one-shot allocations, with a swappable baseline.

For allocations ``A_bk`` (instance ``b``, sample ``k``) with makespans ``L_bk``::

    grad J ~ 1/(B K) sum_bk (L_bk - b_bk) grad log pi(A_bk | s_b)

``batch`` (the paper): ``b_bk = mean_{b'k'} L_b'k'``. ``instance``: ``b_bk = mean_k' L_bk'``, the
mean of the ``K`` samples of the same instance; measured in issue 3 to make the gradient
estimate about 13x more coherent than the batch mean. ``greedy`` (self-critical, Rennie et al.
2017; the rollout baseline of Kool et al. 2019): ``b_bk`` is the makespan of the greedy
(argmax) allocation of instance ``b``, so only samples that beat the greedy decoding are made
likelier, which aims the training at the allocation greedy decoding returns. With ``normalise``
the advantages are divided by their standard deviation over the batch.

Per-robot credit (optional, ``robot_credit = lambda > 0``) adds a shaped term that gives each
task the relative excess length of the robot it went to::

    loss += lambda * mean_bk sum_j c_{bk a_j} log p(a_j)
    c_bki = (L_bki - mean_i L_bki) / mean_i L_bki

so tasks on robots longer than their sample's average are pushed to other robots (a load
balancing signal the makespan alone gives only through its longest robot). It is not an
unbiased gradient of the makespan.
"""

from __future__ import annotations

import torch

from halo_vrp.errors import HaloError

BASELINES = ("instance", "batch", "greedy")


def advantages(
    cost: torch.Tensor,
    baseline: str = "instance",
    normalise: bool = False,
    greedy: torch.Tensor | None = None,
) -> torch.Tensor:
    """``L - b`` for costs of shape (B, K), optionally divided by their std.

    ``greedy`` (B,): makespans of the greedy allocations, needed by the ``greedy`` baseline.
    """
    if baseline == "greedy":
        if greedy is None or greedy.shape != cost.shape[:1]:
            raise HaloError("the greedy baseline needs one greedy makespan per instance")
        adv = cost - greedy.to(cost.dtype)[:, None]
    elif baseline == "batch":
        adv = cost - cost.mean()
    elif baseline == "instance":
        if cost.shape[1] < 2:
            raise HaloError("the instance baseline needs at least 2 samples per instance")
        adv = cost - cost.mean(dim=1, keepdim=True)
    else:
        raise HaloError(f"unknown baseline {baseline!r}; choose from {BASELINES}")
    if normalise:
        adv = adv / (adv.std() + 1e-8)
    return adv


def reinforce_loss(
    log_prob: torch.Tensor,
    cost: torch.Tensor,
    baseline: str = "instance",
    normalise: bool = False,
    greedy: torch.Tensor | None = None,
) -> torch.Tensor:
    """Surrogate loss whose gradient is the REINFORCE estimate.

    Parameters
    ----------
    log_prob
        (B, K): ``log pi(A_bk | s_b)``, the sum over tasks of the chosen robots' log-probabilities.
    cost
        (B, K): makespans ``L_bk`` (no gradient).
    greedy
        (B,): greedy makespans, for the ``greedy`` baseline.
    """
    greedy = None if greedy is None else greedy.detach()
    adv = advantages(cost.detach().to(log_prob.dtype), baseline, normalise, greedy)
    return (adv * log_prob).mean()


def robot_credit_loss(
    task_log_prob: torch.Tensor, assign: torch.Tensor, lengths: torch.Tensor
) -> torch.Tensor:
    """The per-robot credit term (without ``lambda``).

    Parameters
    ----------
    task_log_prob
        (B, K, N): log-probability of each task's chosen robot.
    assign
        (B, K, N): the chosen robots.
    lengths
        (B, K, M): route lengths of the sampled allocations (no gradient).
    """
    lengths = lengths.detach().to(task_log_prob.dtype)
    mean = lengths.mean(-1, keepdim=True)
    credit = (lengths - mean) / (mean + 1e-8)
    return (torch.gather(credit, 2, assign) * task_log_prob).sum(-1).mean()
