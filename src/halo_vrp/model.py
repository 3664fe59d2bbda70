"""The HALO allocator network: a multi-channel heterogeneous GNN and one softmax over robots.

Shapes use ``B`` graphs, ``M`` robots and ``N`` tasks (padded, see :mod:`halo_vrp.graph`),
hidden size ``d`` and ``H`` attention heads.

Forward pass (SPEC section 3; the paper's Methods section)::

    h_t^0 = W_n x_t + b_n                         task embedding,   x_t = location [+ polar]
    h_r^0 = W_m x_r + b_m                         robot embedding,  x_r = loc, depot, rho [+ ...]
    for each layer l:
        a_tau = RR(h_r^l ; robot-robot edges)     GIN (paper) or GATv2 with relative geometry
        a_r   = TR(h_r^l <- h_t^l ; task-robot)   GAT (paper) or GATv2, H heads
        a_n   = GIN(h_t^l ; task kNN edges)
        h_r^{l+1} = mean(h_r^l, a_tau, a_r)       COMBINE
        h_t^{l+1} = mean(h_t^l, a_n)
        [h <- h + FFN(LayerNorm(h))]              default only
    u_ij = C tanh( (W_q h_r_i) . (W_k h_t_j) / sqrt(d) [+ pair_ij] ) [- prior_ij]
    [u_ij -= price_r(estimated load of robot i under softmax(u))]  load_rounds times
    log P_ji = log_softmax_{i in view(j)} u_ij    (B, N, M), -inf outside the view

Two named configurations (:meth:`ModelConfig.named`): ``paper`` is the network as published;
``default`` changes it where measurements (issue 3, ``benchmarks/results/ablation.md``) showed
it falls short. With one depot the paper's robots are identical inputs and its policy is
exactly uniform; the default gives each robot an anchor angle (a quantile of the task angles
weighted by each task's estimated route cost, the symmetry breaker), per-instance relative
features, dynamic multi-head attention, an attention robot-robot channel, two layers, a
pairwise geometric compatibility term, and a learnable angular prior that starts the policy at
"each task to the robot of the nearest anchor" (a sweep of equal estimated cost), with the
learned scores bounded by ``C = 3`` so that training refines the sector borders rather than
drifting away from them, and three rounds of load feedback that price each robot by the
expected load the network's own softmax gives it (greedy decoding of a one-shot network
otherwise leaves the longest route about 9 % above the mean at 5 robots).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources
from pathlib import Path

import torch
from torch import nn

from halo_vrp.errors import HaloError
from halo_vrp.graph import GraphBatch
from halo_vrp.load_rounds import HARD_ESTIMATES, OWN_SET_K, hard_rounds

FORMAT = "halo_vrp.model"
FORMAT_VERSION = 1
ATTENTIONS = ("gat", "gatv2")
ROBOT_CHANNELS = ("gin", "attention")
SYMMETRIES = ("none", "index", "mass", "cost")
LOAD_ESTIMATES = ("linear", *HARD_ESTIMATES)


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of :class:`HaloNet`.

    Parameters
    ----------
    hidden
        Embedding size ``d`` (paper: 64).
    layers
        Message-passing layers (paper: 1).
    heads
        Attention heads of the task-to-robot (and attention robot-robot) channel; ``hidden``
        must be divisible by it.
    attention
        ``gat``: static attention ``e_ij = LeakyReLU(a_d^T W h_i + a_s^T W h_j)`` (the paper);
        ``gatv2``: dynamic attention ``e_ij = a^T LeakyReLU(W_d h_i + W_s h_j + W_e e_ij)``.
    robot_channel
        ``gin``: ``MLP((1 + eps) h_i + sum_{u in N_tau(i)} h_u)`` (the paper); ``attention``:
        GATv2 over the robots in view (self included) with edge features
        ``(l_u - l_i, cos(phi_u - phi_i), sin(phi_u - phi_i))``.
    symmetry
        Robot symmetry breaker, an angle ``phi_i`` fed as ``(cos, sin)``. ``none`` (the paper);
        ``index``: ``phi_i = 2 pi (rank_i + 1/2) / M``; ``mass``: ``phi_i`` is the
        ``(rank_i + 1/2) / M`` quantile of the task angles around the fleet centroid, so the
        anchors split the task mass equally for every instance; ``cost``: the same quantile
        of the task angles weighted by each task's estimated share of a route (its mean
        distance to its two nearest tasks plus ``2 M / N`` times its distance from the fleet
        centroid, the sweep's estimate), so sectors reaching far carry fewer tasks.
        ``rank_i`` orders robots by their angle around the fleet centroid, then by index
        (robots at one depot: by index). All work for any fleet size.
    relative
        Per-instance features: robots get their offset from the fleet centroid, the offset of
        the task centroid from them and ``1 / M``; tasks get ``(cos, sin, radius)`` around the
        fleet centroid; task-robot attention gets the edge feature ``(t_j - l_i, |t_j - l_i|)``.
    ffn
        A residual feed-forward block after each COMBINE.
    clip
        ``C`` of the tanh clipping of the learned compatibility scores (0: none); the prior is
        added after the clipping, so ``C`` bounds how far the network moves a task from the
        prior's choice.
    knn
        ``k`` of the task-task graph the policy builds for this model.
    pair
        Add a pairwise geometric term to the compatibility score:
        ``u_ij += MLP(cos(theta_j - phi_i), sin(theta_j - phi_i), t_j - l_i, |t_j - l_i|)``
        with ``theta_j`` the task's angle around the fleet centroid and ``phi_i`` the robot's
        anchor (needs ``symmetry != "none"``).
    prior
        Initial weight ``w_0`` of a learnable angular prior added to the compatibility score,
        ``u_ij -= softplus(w) (M / 2 pi)^2 2 (1 - cos(theta_j - phi_i))``, about
        ``-softplus(w) s^2`` for a task ``s`` anchor spacings away from robot ``i``'s anchor:
        at initialisation greedy decoding sends each task to the robot of the nearest anchor
        (with ``mass`` anchors, a sweep of equal task counts), and training refines it.
        ``softplus(w) = w_0`` at initialisation; 0: no prior. Needs a symmetry breaker.
    load_rounds
        Rounds of load feedback after the scores (0: none). Each round prices every robot by
        the load ``L_i`` the current softmax ``P`` gives it (``load_estimate``) and subtracts
        the price from its scores::

            x_i   = (L_i / mean_i' L_i' - 1, (M / N) sum_j P_ji - 1)
            u_ji -= a_r x_i0 + MLP_r(x_i)

        A one-shot network balances loads only through what message passing tells each robot;
        this gives it its own loads, so greedy decoding can even them out (the prices
        ``--balance`` searches for with the router, here router-free).
    load_estimate
        How a round estimates a robot's route length (``s_j``: the mean distance of task ``j``
        to its two nearest tasks, ``d_ji = |t_j - l_i|``):

        - ``linear``: ``L_i = sum_j P_ji (s_j + 2 (M / N) d_ji)``, the sweep's estimate
          (differentiable);
        - ``own-set``: on the hard allocation ``A_j = argmax_i P_ji``, ``L_i = sum_{A_j = i}
          s_ji + 0.73 x 2 max_{A_j = i} d_ji``, with ``s_ji`` the mean distance of ``j`` to its
          two nearest tasks *of the same robot* (among its 16 nearest; a missing one counts the
          16th distance; :mod:`halo_vrp.load_rounds`);
        - ``hull``: on the hard allocation, ``L_i = sqrt(P_i^2 + 0.7124^2 c_i A_i)`` with
          ``A_i``, ``P_i`` the area and perimeter of the convex hull of robot ``i``'s ``c_i``
          tasks, its position and its depot (:mod:`halo_vrp.load_rounds`). On routed allocations
          of generated instances it predicts a robot's route length relative to the fleet's
          mean with an error of 1.3-3 % in most cases (``benchmarks/fit_hull_estimate.py``).

        No gradient flows through the hard estimates, so their rounds have no MLP (``u_ji -=
        a_r x_i0``, the gains are their only parameters) and run compiled
        (:mod:`halo_vrp.load_rounds`).
    load_keep_best
        Hard estimates only: stop the prices at the round whose allocation has the shortest
        estimated longest route (the rounds after it are dropped), instead of the last round.
    load_price, load_decay
        Initial gain ``a_r = load_price * load_decay^r`` of round ``r = 0, 1, ...`` (learnable):
        decaying gains let many rounds settle instead of oscillating around the balance. The
        MLPs' last layers start at zero, so with ``load_price = 0`` a trained model gains the
        rounds without changing.
    """

    hidden: int = 64
    layers: int = 1
    heads: int = 1
    attention: str = "gat"
    robot_channel: str = "gin"
    symmetry: str = "none"
    relative: bool = False
    ffn: bool = False
    clip: float = 10.0
    knn: int = 8
    pair: bool = False
    prior: float = 0.0
    load_rounds: int = 0
    load_price: float = 0.0
    load_estimate: str = "linear"
    load_decay: float = 1.0
    load_keep_best: bool = False

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.layers < 1 or self.heads < 1:
            raise HaloError("hidden, layers and heads must be positive")
        if self.hidden % self.heads:
            raise HaloError(f"hidden ({self.hidden}) must be divisible by heads ({self.heads})")
        for name, value, allowed in (
            ("attention", self.attention, ATTENTIONS),
            ("robot_channel", self.robot_channel, ROBOT_CHANNELS),
            ("symmetry", self.symmetry, SYMMETRIES),
            ("load_estimate", self.load_estimate, LOAD_ESTIMATES),
        ):
            if value not in allowed:
                raise HaloError(f"unknown {name} {value!r}; choose from {allowed}")
        if (self.pair or self.prior) and self.symmetry == "none":
            raise HaloError("pair and prior need a symmetry breaker (symmetry index, mass or cost)")
        if self.prior < 0:
            raise HaloError(f"prior must be non-negative, got {self.prior}")
        if self.clip < 0 or self.knn < 0 or self.load_rounds < 0:
            raise HaloError("clip, knn and load_rounds must be non-negative")
        if self.load_price and not self.load_rounds:
            raise HaloError("load_price needs load_rounds >= 1")
        if not 0 < self.load_decay <= 1:
            raise HaloError(f"load_decay must lie in (0, 1], got {self.load_decay}")
        if self.load_keep_best and self.load_estimate not in HARD_ESTIMATES:
            raise HaloError(f"load_keep_best needs a hard load_estimate {HARD_ESTIMATES}")

    @classmethod
    def named(cls, name: str) -> ModelConfig:
        """The ``paper`` or ``default`` configuration."""
        if name not in PRESETS:
            raise HaloError(f"unknown model configuration {name!r}; choose from {list(PRESETS)}")
        return PRESETS[name]

    @classmethod
    def from_dict(cls, data: dict) -> ModelConfig:
        known = {f.name for f in fields(cls)}
        extra = set(data) - known
        if extra:
            raise HaloError(f"unknown model configuration keys {sorted(extra)}")
        return cls(**data)


PRESETS = {
    "paper": ModelConfig(),
    "default": ModelConfig(
        layers=2,
        heads=4,
        attention="gatv2",
        robot_channel="attention",
        symmetry="cost",
        relative=True,
        ffn=True,
        pair=True,
        prior=3.0,
        clip=3.0,
        load_rounds=60,
        load_price=4.0,
        load_decay=0.95,
        load_estimate="hull",
        load_keep_best=True,
    ),
}


def _masked_softmax(scores: torch.Tensor, mask: torch.Tensor, dim: int) -> torch.Tensor:
    """Softmax over ``dim`` restricted to ``mask``; all-masked rows give zeros."""
    scores = scores.masked_fill(~mask, -1e9)
    return torch.softmax(scores, dim=dim) * mask


class DenseGIN(nn.Module):
    """GIN (Xu et al. 2019) on a dense adjacency.

    ``a_i = MLP((1 + eps) h_i + sum_{u : adj[i, u]} h_u)``.

    Shapes: ``h`` (B, S, d), ``adj`` (B, S, S) bool -> (B, S, d).
    """

    def __init__(self, d: int) -> None:
        super().__init__()
        self.eps = nn.Parameter(torch.zeros(1))
        self.mlp = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, d))

    def forward(self, h: torch.Tensor, adj: torch.Tensor, edge=None) -> torch.Tensor:
        return self.mlp((1 + self.eps) * h + adj.to(h.dtype) @ h)


class DenseGAT(nn.Module):
    """Bipartite multi-head graph attention, source nodes into destination nodes.

    Static (GAT, Velickovic et al. 2018)::

        e_ij = LeakyReLU(a_d . W_d h_i + a_s . W_s h_j [+ a_e . W_e e_ij])

    dynamic (GATv2, Brody et al. 2022)::

        e_ij = a . LeakyReLU(W_d h_i + W_s h_j [+ W_e e_ij])

    per head; ``alpha_ij = softmax_{j : adj[i, j]} e_ij``;
    ``a_i = concat_h sum_j alpha_ij W_s h_j + b``.

    Shapes: ``h_dst`` (B, D, d), ``h_src`` (B, S, d), ``adj`` (B, D, S) bool, ``edge``
    (B, D, S, e) or None -> (B, D, d). Destinations without sources get ``b``.
    """

    def __init__(self, d: int, heads: int, dynamic: bool, edge_dim: int = 0) -> None:
        super().__init__()
        self.h, self.c, self.dynamic = heads, d // heads, dynamic
        self.w_s = nn.Linear(d, d, bias=False)
        self.w_d = nn.Linear(d, d, bias=False)
        self.w_e = nn.Linear(edge_dim, d, bias=False) if edge_dim else None
        self.att = nn.Parameter(torch.randn(heads, self.c) / math.sqrt(self.c))
        if not dynamic:
            self.att_d = nn.Parameter(torch.randn(heads, self.c) / math.sqrt(self.c))
        self.bias = nn.Parameter(torch.zeros(d))

    def forward(
        self, h_dst: torch.Tensor, h_src: torch.Tensor, adj: torch.Tensor, edge=None
    ) -> torch.Tensor:
        b, nd, _ = h_dst.shape
        ns = h_src.shape[1]
        xs = self.w_s(h_src).view(b, ns, self.h, self.c)
        xd = self.w_d(h_dst).view(b, nd, self.h, self.c)
        xe = None
        if self.w_e is not None and edge is not None:
            xe = self.w_e(edge).view(b, nd, ns, self.h, self.c)
        if self.dynamic:
            z = xd[:, :, None] + xs[:, None]
            if xe is not None:
                z = z + xe
            e = (nn.functional.leaky_relu(z, 0.2) * self.att).sum(-1)  # (B, D, S, H)
        else:
            e = (xd * self.att_d).sum(-1)[:, :, None] + (xs * self.att).sum(-1)[:, None]
            if xe is not None:
                e = e + (xe * self.att).sum(-1)
            e = nn.functional.leaky_relu(e, 0.2)
        alpha = _masked_softmax(e, adj[..., None], dim=2)
        out = torch.einsum("bdsh,bshc->bdhc", alpha, xs).reshape(b, nd, self.h * self.c)
        return out + self.bias


class HaloLayer(nn.Module):
    """One round of the three channels and COMBINE (see the module docstring)."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        d = cfg.hidden
        if cfg.robot_channel == "gin":
            self.rr = DenseGIN(d)
        else:
            self.rr = DenseGAT(d, cfg.heads, dynamic=True, edge_dim=4)
        self.tr = DenseGAT(
            d, cfg.heads, dynamic=cfg.attention == "gatv2", edge_dim=3 if cfg.relative else 0
        )
        self.tt = DenseGIN(d)
        self.gin_rr = cfg.robot_channel == "gin"
        self.ffn_r = self.ffn_t = None
        if cfg.ffn:
            self.ffn_r, self.ffn_t = (
                nn.Sequential(nn.LayerNorm(d), nn.Linear(d, 2 * d), nn.ReLU(), nn.Linear(2 * d, d))
                for _ in range(2)
            )

    def forward(self, h_t, h_r, g: GraphBatch, rr_adj, rr_edge, tr_edge):
        if self.gin_rr:
            a_tau = self.rr(h_r, rr_adj)
        else:
            a_tau = self.rr(h_r, h_r, rr_adj, rr_edge)
        a_r = self.tr(h_r, h_t, g.task_robot, tr_edge)
        a_n = self.tt(h_t, g.task_task)
        h_r = (h_r + a_tau + a_r) / 3
        h_t = (h_t + a_n) / 2
        if self.ffn_r is not None:
            h_r = h_r + self.ffn_r(h_r)
            h_t = h_t + self.ffn_t(h_t)
        return h_t, h_r


def _angle(v: torch.Tensor) -> torch.Tensor:
    """Angle in ``[0, 2 pi)`` of vectors ``(..., 2)``."""
    return torch.remainder(torch.atan2(v[..., 1], v[..., 0]), 2 * math.pi)


def robot_anchors(
    g: GraphBatch,
    mode: str,
    shift: torch.Tensor | None = None,
    spacing: torch.Tensor | None = None,
) -> torch.Tensor:
    """Symmetry-breaking angle ``phi`` of each robot, shape ``(B, M)`` (see ModelConfig).

    ``shift`` (B,) in ``[0, 1)`` replaces the ``1/2`` of ``(rank_i + 1/2) / M``: it turns every
    anchor by the same fraction of a sector (of the task mass, for ``mass``), the way a sweep
    tries several starting angles. Training always uses ``1/2``. ``spacing``: :func:`_spacing`
    of ``g`` when the caller has it already.
    """
    rmask, tmask = g.robot_mask, g.task_mask
    m_real = rmask.sum(1, keepdim=True).clamp(min=1)
    centre = (g.robot_xy * rmask[..., None]).sum(1, keepdim=True) / m_real[..., None]
    off = g.robot_xy - centre
    key = torch.where(off.norm(dim=-1) > 1e-6, _angle(off), -1.0)
    key = torch.where(rmask, key, 10.0)  # padding last
    m = key.shape[1]
    order = torch.argsort(key + torch.arange(m) * 1e-7, dim=1, stable=True)
    rank = torch.argsort(order, dim=1).float()
    off_q = 0.5 if shift is None else shift.to(rank.dtype)[:, None]
    q = (rank + off_q) / m_real
    if mode == "index":
        return 2 * math.pi * q
    theta = torch.where(tmask, _angle(g.task_xy - centre), 10.0)
    theta, by_angle = torch.sort(theta, dim=1)
    n_real = tmask.sum(1, keepdim=True)
    if theta.shape[1] == 0:
        return 2 * math.pi * q
    if mode == "cost":
        weight = torch.gather(_route_share(g, centre, spacing), 1, by_angle)  # (B, N), padding 0
        mid = weight.cumsum(1) - 0.5 * weight  # a task sits where its middle falls
        frac = mid / weight.sum(1, keepdim=True).clamp(min=1e-12)
        idx = torch.searchsorted(frac.contiguous(), q.contiguous())
    else:
        idx = (q * n_real).floor().long()
    idx = idx.clamp(max=(n_real - 1).clamp(min=0))
    phi = torch.gather(theta, 1, idx.clamp(min=0))
    return torch.where(n_real > 0, phi, 2 * math.pi * q)


def _route_share(
    g: GraphBatch, centre: torch.Tensor, spacing: torch.Tensor | None = None
) -> torch.Tensor:
    """Each task's estimated share of a route, shape ``(B, N)``, 0 for padding.

    The sweep construction's estimate (:mod:`halo_vrp.baselines.sweep`): the mean distance to
    the two nearest tasks (the cost of visiting it among its neighbours) plus ``2 M / N`` times
    its distance from ``centre`` (B, 1, 2) (its share of the trip out and back).
    """
    tmask = g.task_mask
    n_real = tmask.sum(1, keepdim=True).clamp(min=1)
    m_real = g.robot_mask.sum(1, keepdim=True).clamp(min=1)
    spacing = _spacing(g) if spacing is None else spacing
    radial = (g.task_xy - centre).norm(dim=-1)
    share = spacing + 2.0 * radial * m_real / n_real + 1e-9
    return torch.where(tmask, share, 0.0)


def _task_neighbours(g: GraphBatch, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Each task's ``k`` nearest other tasks, nearest first: distances and indices (B, N, <=k).

    A missing neighbour (padding, or fewer than ``k`` other tasks) has distance ``inf``.
    """
    tmask = g.task_mask
    n = tmask.shape[1]
    far = ~(tmask[:, None, :] & tmask[:, :, None]) | torch.eye(n, dtype=torch.bool)[None]
    d = torch.cdist(g.task_xy, g.task_xy).masked_fill(far, math.inf)
    near = d.topk(min(k, n), dim=-1, largest=False)
    return near.values, near.indices


def _spacing(g: GraphBatch, near: torch.Tensor | None = None) -> torch.Tensor:
    """Mean distance of each task to its two nearest tasks, shape ``(B, N)``, 0 for padding.

    ``near``: the distances of :func:`_task_neighbours` (any ``k >= 2``) when the caller has them.
    """
    near = (_task_neighbours(g, 2)[0] if near is None else near)[..., :2]  # (B, N, <=2)
    spacing = torch.where(near.isfinite(), near, 0.0).sum(-1) / near.isfinite().sum(-1).clamp(min=1)
    return torch.where(g.task_mask, spacing, 0.0)


def _price_mlp() -> nn.Module:
    mlp = nn.Sequential(nn.Linear(2, 16), nn.ReLU(), nn.Linear(16, 1))
    nn.init.zeros_(mlp[2].weight)  # starts as no price: the model's scores are unchanged
    nn.init.zeros_(mlp[2].bias)
    return mlp


class HaloNet(nn.Module):
    """The allocator: ``forward(graph) -> log P`` of shape ``(B, N, M)``.

    ``log P[b, j, i]`` is the log-probability that task ``j`` goes to robot ``i``; it sums (in
    probability) to one over the robots that see task ``j`` and is ``-inf`` for the others, for
    padding, and for tasks no robot sees.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = cfg = config
        d = cfg.hidden
        task_in = 2 + (3 if cfg.relative else 0)
        robot_in = 5 + (5 if cfg.relative else 0) + (2 if cfg.symmetry != "none" else 0)
        self.embed_t = nn.Linear(task_in, d)
        self.embed_r = nn.Linear(robot_in, d)
        self.layers = nn.ModuleList(HaloLayer(cfg) for _ in range(cfg.layers))
        self.w_q = nn.Linear(d, d, bias=False)
        self.w_k = nn.Linear(d, d, bias=False)
        self.prior = None
        if cfg.prior > 0:  # softplus^{-1}(w_0)
            w0 = cfg.prior if cfg.prior > 20 else math.log(math.expm1(cfg.prior))
            self.prior = nn.Parameter(torch.tensor(w0))
        self.pair = None
        if cfg.pair:
            self.pair = nn.Sequential(nn.Linear(5, 16), nn.ReLU(), nn.Linear(16, 1))
        # the hard estimates carry no gradient: their rounds' only parameters are the gains
        mlps = cfg.load_rounds if cfg.load_estimate == "linear" else 0
        self.prices = nn.ModuleList(_price_mlp() for _ in range(mlps))
        self.price_gain = None
        if cfg.load_rounds:
            decay = cfg.load_decay ** torch.arange(cfg.load_rounds, dtype=torch.float32)
            self.price_gain = nn.Parameter(float(cfg.load_price) * decay)

    def pair_features(self, g: GraphBatch, phi: torch.Tensor) -> torch.Tensor:
        """(B, N, M, 5): ``(cos, sin)(theta_j - phi_i), t_j - l_i, |t_j - l_i|``."""
        rmask = g.robot_mask
        m_real = rmask.sum(1, keepdim=True).clamp(min=1)
        centre = (g.robot_xy * rmask[..., None]).sum(1, keepdim=True) / m_real[..., None]
        theta = _angle(g.task_xy - centre)  # (B, N)
        delta = theta[:, :, None] - phi[:, None, :]
        diff = g.task_xy[:, :, None] - g.robot_xy[:, None]  # (B, N, M, 2)
        return torch.cat(
            [delta.cos()[..., None], delta.sin()[..., None], diff, diff.norm(dim=-1, keepdim=True)],
            -1,
        )

    def features(
        self,
        g: GraphBatch,
        anchor_shift: torch.Tensor | None = None,
        spacing: torch.Tensor | None = None,
    ):
        """Input features and edge features: ``x_t`` (B, N, .), ``x_r`` (B, M, .), ...

        ``anchor_shift`` (B,) and ``spacing`` (B, N): see :func:`robot_anchors`.
        """
        cfg = self.config
        rmask, tmask = g.robot_mask, g.task_mask
        x_t = [g.task_xy]
        x_r = [g.robot_xy, g.depot_xy, g.rho[..., None]]
        m_real = rmask.sum(1, keepdim=True).clamp(min=1)
        eye = torch.eye(rmask.shape[1], dtype=torch.bool)[None] & rmask[:, :, None]
        phi = None
        if cfg.symmetry != "none":
            phi = robot_anchors(g, cfg.symmetry, anchor_shift, spacing)
            x_r.append(torch.stack([phi.cos(), phi.sin()], -1))
        tr_edge = None
        if cfg.relative:
            centre = (g.robot_xy * rmask[..., None]).sum(1, keepdim=True) / m_real[..., None]
            n_real = tmask.sum(1, keepdim=True).clamp(min=1)
            t_centre = (g.task_xy * tmask[..., None]).sum(1, keepdim=True) / n_real[..., None]
            rel = g.task_xy - centre
            radius = rel.norm(dim=-1, keepdim=True)
            ang = _angle(rel)[..., None]
            x_t.append(torch.cat([ang.cos(), ang.sin(), radius], -1))
            x_r += [
                g.robot_xy - centre,
                t_centre - g.robot_xy,
                (1.0 / m_real)[..., None].expand(-1, rmask.shape[1], 1),
            ]
            diff = g.task_xy[:, None] - g.robot_xy[:, :, None]  # (B, M, N, 2)
            tr_edge = torch.cat([diff, diff.norm(dim=-1, keepdim=True)], -1)
        rr_adj = g.robot_robot
        rr_edge = None
        if cfg.robot_channel == "attention":
            rr_adj = rr_adj | eye
            dxy = g.robot_xy[:, None] - g.robot_xy[:, :, None]  # (B, M, M, 2): l_u - l_i
            if phi is None:
                dphi = torch.zeros_like(dxy)
            else:
                delta = phi[:, None] - phi[:, :, None]
                dphi = torch.stack([delta.cos(), delta.sin()], -1)
            rr_edge = torch.cat([dxy, dphi], -1)
        x_t = torch.cat(x_t, -1) * tmask[..., None]
        x_r = torch.cat(x_r, -1) * rmask[..., None]
        return x_t, x_r, rr_adj, rr_edge, tr_edge, phi

    def forward(self, g: GraphBatch, anchor_shift: torch.Tensor | None = None) -> torch.Tensor:
        """``log P`` (B, N, M); ``anchor_shift`` (B,) turns the symmetry breaker's anchors."""
        # the task neighbours feed the cost anchors and the load feedback: computed once
        near = spacing = None
        rounds = self.config.load_rounds
        if rounds or self.config.symmetry == "cost":
            own_set = rounds and self.config.load_estimate == "own-set"
            near = _task_neighbours(g, OWN_SET_K if own_set else 2)
            spacing = _spacing(g, near[0])
        x_t, x_r, rr_adj, rr_edge, tr_edge, phi = self.features(g, anchor_shift, spacing)
        h_t, h_r = self.embed_t(x_t), self.embed_r(x_r)
        for layer in self.layers:
            h_t, h_r = layer(h_t, h_r, g, rr_adj, rr_edge, tr_edge)
        q, k = self.w_q(h_r), self.w_k(h_t)
        u = k @ q.transpose(1, 2) / math.sqrt(q.shape[-1])  # (B, N, M)
        pf = None
        if self.pair is not None or self.prior is not None:
            pf = self.pair_features(g, phi)  # (B, N, M, 5)
        if self.pair is not None:
            u = u + self.pair(pf)[..., 0]
        if self.config.clip > 0:
            u = self.config.clip * torch.tanh(u)
        if self.prior is not None:  # added after the clipping: the learned terms stay bounded
            m_real = g.robot_mask.sum(1).clamp(min=1).to(u.dtype)[:, None, None]
            spacing2 = (m_real / (2 * math.pi)) ** 2 * 2 * (1 - pf[..., 0])
            u = u - nn.functional.softplus(self.prior) * spacing2
        view = g.task_robot.transpose(1, 2)  # (B, N, M)
        if rounds:
            u = self._load_feedback(g, u, view, spacing, near)
        logp = torch.log_softmax(u.masked_fill(~view, -1e9), dim=-1)
        return logp.masked_fill(~view, -math.inf)

    def _load_feedback(
        self,
        g: GraphBatch,
        u: torch.Tensor,
        view: torch.Tensor,
        spacing: torch.Tensor,
        near: tuple[torch.Tensor, torch.Tensor],
    ) -> torch.Tensor:
        """``u`` (B, N, M) less the load prices of ``load_rounds`` rounds (see ModelConfig).

        ``view`` (B, N, M) bool: robots that see each task; ``spacing`` (B, N): :func:`_spacing`;
        ``near``: :func:`_task_neighbours` (``OWN_SET_K`` of them for ``own-set``). The returned
        scores may hold ``-1e9`` where ``view`` is false.
        """
        dist = (g.task_xy[:, :, None] - g.robot_xy[:, None]).norm(dim=-1)  # (B, N, M)
        estimate = self.config.load_estimate
        if estimate in HARD_ESTIMATES:  # compiled rounds, see halo_vrp.load_rounds
            xy = (g.task_xy, g.robot_xy, g.depot_xy)
            x = hard_rounds(
                *(t.detach().numpy() for t in (u, view, near[1], near[0], dist)),
                *(t.detach().double().numpy() for t in xy),
                g.robot_mask.numpy(),
                self.price_gain.detach().double().numpy(),
                HARD_ESTIMATES.index(estimate),
                self.config.load_keep_best,
            )
            x = torch.as_tensor(x, dtype=u.dtype)  # (R, B, M)
            return u - (self.price_gain[:, None, None] * x).sum(0)[:, None, :]
        rmask = g.robot_mask.to(u.dtype)  # float masks, converted once for all rounds
        viewf = view.to(u.dtype)
        m_real = rmask.sum(1).clamp(min=1)[:, None]  # (B, 1)
        per_task = m_real / g.task_mask.sum(1).clamp(min=1).to(u.dtype)[:, None]  # M / N
        cost = spacing[..., None] + 2 * per_task[..., None] * dist
        # masked once: the prices shift whole columns, so the masked entries stay masked
        u = u.masked_fill(~view, -1e9)
        for gain, mlp in zip(self.price_gain, self.prices, strict=True):
            p = torch.softmax(u, dim=-1) * viewf  # (B, N, M)
            load = (p * cost).sum(1)  # (B, M)
            mean = (load * rmask).sum(1, keepdim=True) / m_real
            share = p.sum(1) * per_task - 1
            x = torch.stack([load / mean.clamp(min=1e-9) - 1, share], -1) * rmask[..., None]
            u = u - (gain * x[..., 0] + mlp(x)[..., 0])[:, None, :]
        return u


def with_load_feedback(
    model: HaloNet,
    rounds: int,
    price: float,
    decay: float = 1.0,
    estimate: str = "linear",
    keep_best: bool = False,
) -> HaloNet:
    """A copy of ``model`` with ``rounds`` load-feedback rounds of initial gains ``price decay^r``.

    The trained weights are copied; the rounds' MLPs start at zero, so the new network prices
    each robot by ``price decay^r (L_i / mean L - 1)`` in round ``r``, ``L`` by ``estimate``,
    ``keep_best`` as ``load_keep_best`` (see :class:`ModelConfig`).
    """
    rounds_keys = ("prices.", "price_gain")  # the state_dict entries of the rounds
    changes = {"load_decay": decay, "load_estimate": estimate, "load_keep_best": keep_best}
    if not rounds:  # the plain network: no estimate to speak of
        changes = {"load_decay": 1.0, "load_estimate": "linear", "load_keep_best": False}
    fed = HaloNet(replace(model.config, load_rounds=rounds, load_price=price, **changes))
    own = {k: v for k, v in model.state_dict().items() if not k.startswith(rounds_keys)}
    missing, unexpected = fed.load_state_dict(own, strict=False)
    if unexpected or any(not k.startswith(rounds_keys) for k in missing):
        raise HaloError(f"cannot add load feedback: {missing} {unexpected}")
    return fed.eval()


def save_model(model: HaloNet, path: str | Path) -> Path:
    """Write ``{format, version, config, state_dict}`` to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "config": asdict(model.config),
            "state_dict": model.state_dict(),
        },
        path,
    )
    return path


def model_from_checkpoint(data: dict, source: str = "checkpoint") -> HaloNet:
    """Rebuild a :class:`HaloNet` from a loaded checkpoint dict, strictly."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise HaloError(f"{source} is not a halo_vrp model checkpoint")
    if data.get("version") != FORMAT_VERSION:
        raise HaloError(
            f"{source} has checkpoint format version {data.get('version')}, "
            f"this halo_vrp reads version {FORMAT_VERSION}"
        )
    model = HaloNet(ModelConfig.from_dict(data["config"]))
    try:
        model.load_state_dict(data["state_dict"], strict=True)
    except RuntimeError as err:
        first = str(err).splitlines()[0]
        raise HaloError(f"{source} does not match its configuration: {first}") from None
    model.eval()
    return model


def load_model(path: str | Path) -> HaloNet:
    """Load a model written by :func:`save_model` (or a training checkpoint's weights)."""
    path = Path(path)
    if not path.is_file():
        raise HaloError(f"no model checkpoint at {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for unreadable files
        raise HaloError(
            f"cannot read model checkpoint {path}: not a torch checkpoint ({type(err).__name__})"
        ) from None
    if isinstance(data, dict) and "model" in data and "format" not in data:
        data = data["model"]  # a training checkpoint
    return model_from_checkpoint(data, str(path))


def load_default_model(name: str = "default") -> HaloNet:
    """The shipped weights ``halo_vrp/weights/{name}.pt`` (``default``, ``paper`` or ``online``)."""
    ref = resources.files("halo_vrp") / "weights" / f"{name}.pt"
    with resources.as_file(ref) as path:
        if not path.is_file():
            raise HaloError(f"no shipped weights named {name!r}")
        return load_model(path)
