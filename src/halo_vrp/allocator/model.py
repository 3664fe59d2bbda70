"""The HALO allocator network: a multi-channel heterogeneous GNN and one softmax over robots.

Shapes use ``B`` graphs, ``M`` robots and ``N`` tasks (padded, see ``halo_vrp.allocator.graph``),
hidden size ``d`` and ``H`` attention heads.

Forward pass (the seed paper's Methods section)::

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
    log P_ji = log_softmax_{i in view(j)} u_ij    (B, N, M), -inf outside the view

Named configurations (``ModelConfig.named``): ``paper`` is the network as published; ``default``
changes it where measurements (docs: design decisions) showed it falls short. With one depot the
paper's robots are identical inputs and its policy is exactly uniform; the default gives each robot
an anchor angle (``halo_vrp.allocator.anchors``, the symmetry breaker), per-instance relative
features, dynamic multi-head attention, an attention robot-robot channel, two layers, a pairwise
geometric compatibility term, and a learnable angular prior that starts the policy at "each task to
the robot of the nearest anchor" (a sweep of equal estimated cost), with the learned scores bounded
by ``C = 3`` so that training refines the sector borders rather than drifting away from them.
Decoding (anchor turns, greedy, samples, load-feedback rounds) is ``halo_vrp.allocator.policy``'s.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, fields, replace
from importlib import resources
from pathlib import Path

import torch
from torch import nn

from halo_vrp.allocator.anchors import angle, robot_anchors, task_spacing
from halo_vrp.allocator.graph import GraphBatch
from halo_vrp.allocator.layers import DenseGAT, DenseGIN
from halo_vrp.errors import HaloError

FORMAT = "halo_vrp.model"  # the checkpoints' format name, kept from before the allocator's folder
FORMAT_VERSION = 2  # 2: the load-feedback rounds left the network for the decoder
ATTENTIONS = ("gat", "gatv2")
ROBOT_CHANNELS = ("gin", "attention")
SYMMETRIES = ("none", "index", "mass", "cost")
SHIPPED = ("default", "paper", "online")  # the weights in halo_vrp/allocator/weights/


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of ``HaloNet``.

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

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.layers < 1 or self.heads < 1:
            raise HaloError("hidden, layers and heads must be positive")
        if self.hidden % self.heads:
            raise HaloError(f"hidden ({self.hidden}) must be divisible by heads ({self.heads})")
        for name, value, allowed in (
            ("attention", self.attention, ATTENTIONS),
            ("robot_channel", self.robot_channel, ROBOT_CHANNELS),
            ("symmetry", self.symmetry, SYMMETRIES),
        ):
            if value not in allowed:
                raise HaloError(f"unknown {name} {value!r}; choose from {allowed}")
        if (self.pair or self.prior) and self.symmetry == "none":
            raise HaloError("pair and prior need a symmetry breaker (symmetry index, mass or cost)")
        if self.prior < 0:
            raise HaloError(f"prior must be non-negative, got {self.prior}")
        if self.clip < 0 or self.knn < 0:
            raise HaloError("clip and knn must be non-negative")

    @classmethod
    def named(cls, name: str) -> ModelConfig:
        """A named configuration: ``paper``, ``default`` or ``online``."""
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
    ),
}
# the online weights: the default architecture with equal-count ("mass") anchors, the form the
# default had when the online network was fine-tuned from it
PRESETS["online"] = replace(PRESETS["default"], symmetry="mass")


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

    def pair_features(self, g: GraphBatch, phi: torch.Tensor) -> torch.Tensor:
        """(B, N, M, 5): ``(cos, sin)(theta_j - phi_i), t_j - l_i, |t_j - l_i|``."""
        rmask = g.robot_mask
        m_real = rmask.sum(1, keepdim=True).clamp(min=1)
        centre = (g.robot_xy * rmask[..., None]).sum(1, keepdim=True) / m_real[..., None]
        theta = angle(g.task_xy - centre)  # (B, N)
        delta = theta[:, :, None] - phi[:, None, :]
        diff = g.task_xy[:, :, None] - g.robot_xy[:, None]  # (B, N, M, 2)
        diff = torch.cat([diff, diff.norm(dim=-1, keepdim=True)], -1).expand(
            delta.shape[0], -1, -1, -1
        )
        return torch.cat([delta.cos()[..., None], delta.sin()[..., None], diff], -1)

    def features(
        self,
        g: GraphBatch,
        anchor_shift: torch.Tensor | None = None,
        spacing: torch.Tensor | None = None,
    ):
        """Input features and edge features: ``x_t`` (B, N, .), ``x_r`` (B, M, .), ...

        ``anchor_shift`` (B,) and ``spacing`` (B, N): see ``robot_anchors``. With turns of
        one graph (``anchor_shift`` (T,), batch 1) the task inputs keep batch 1 and the robot
        inputs get batch ``T``.
        """
        cfg = self.config
        rmask, tmask = g.robot_mask, g.task_mask
        x_t = [g.task_xy]
        x_r = [g.robot_xy, g.depot_xy, g.rho[..., None]]
        m_real = rmask.sum(1, keepdim=True).clamp(min=1)
        eye = torch.eye(rmask.shape[1], dtype=torch.bool)[None] & rmask[:, :, None]
        phi = None
        if cfg.symmetry != "none":
            phi = robot_anchors(g, cfg.symmetry, anchor_shift, spacing)  # (B or T, M)
            x_r = [x.expand(phi.shape[0], -1, -1) for x in x_r]
            x_r.append(torch.stack([phi.cos(), phi.sin()], -1))
        tr_edge = None
        if cfg.relative:
            centre = (g.robot_xy * rmask[..., None]).sum(1, keepdim=True) / m_real[..., None]
            n_real = tmask.sum(1, keepdim=True).clamp(min=1)
            t_centre = (g.task_xy * tmask[..., None]).sum(1, keepdim=True) / n_real[..., None]
            rel = g.task_xy - centre
            radius = rel.norm(dim=-1, keepdim=True)
            ang = angle(rel)[..., None]
            x_t.append(torch.cat([ang.cos(), ang.sin(), radius], -1))
            x_r += [
                x.expand(x_r[0].shape[0], -1, -1)
                for x in (
                    g.robot_xy - centre,
                    t_centre - g.robot_xy,
                    (1.0 / m_real)[..., None].expand(-1, rmask.shape[1], 1),
                )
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
            rr_edge = torch.cat([dxy.expand(dphi.shape[0], -1, -1, -1), dphi], -1)
        x_t = torch.cat(x_t, -1) * tmask[..., None]
        x_r = torch.cat(x_r, -1) * rmask[..., None]
        return x_t, x_r, rr_adj, rr_edge, tr_edge, phi

    def scores(self, g: GraphBatch, anchor_shift: torch.Tensor | None = None) -> torch.Tensor:
        """Compatibility scores ``u`` (B, N, M) before the softmax; entries outside the view
        (``g.task_robot``) are meaningless. ``anchor_shift`` (B,) turns the anchors.

        Turns of one graph: for ``g`` of batch 1 and ``anchor_shift`` (T,), ``u`` (T, N, M) are
        the scores of each turn. Tasks only hear tasks, so their side of the network does not
        depend on the anchors and runs once; the robots' side runs per turn.
        """
        spacing = task_spacing(g) if self.config.symmetry == "cost" else None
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
        return u

    def forward(self, g: GraphBatch, anchor_shift: torch.Tensor | None = None) -> torch.Tensor:
        """``log P`` (B, N, M); ``anchor_shift`` (B,) turns the symmetry breaker's anchors."""
        return masked_log_softmax(self.scores(g, anchor_shift), g)


def masked_log_softmax(u: torch.Tensor, g: GraphBatch) -> torch.Tensor:
    """``log P`` (B, N, M) from scores ``u`` (B, N, M): a softmax over the robots that see each
    task, ``-inf`` for the others."""
    view = g.task_robot.transpose(1, 2)  # (B, N, M)
    logp = torch.log_softmax(u.masked_fill(~view, -1e9), dim=-1)
    return logp.masked_fill(~view, -math.inf)


def save_model(model: HaloNet, path: str | Path, training: dict | None = None) -> Path:
    """Write ``{format, version, config, state_dict, training}`` to ``path``.

    ``training``: the training configuration that made the weights (a plain dict, see
    ``halo_vrp.train.TrainConfig``), kept so that a checkpoint says how to rebuild it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "config": asdict(model.config),
            "state_dict": model.state_dict(),
            "training": dict(training or {}),
        },
        path,
    )
    return path


def training_record(path: str | Path) -> dict:
    """The training configuration stored in a model file (empty when none was recorded)."""
    data = torch.load(Path(path), map_location="cpu", weights_only=True)
    return dict(data.get("training") or {})


def model_from_checkpoint(data: dict, source: str = "checkpoint") -> HaloNet:
    """Rebuild a ``HaloNet`` from a loaded checkpoint dict, strictly."""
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


def load_network(name_or_path: str | Path) -> HaloNet:
    """The network of shipped weights by name (one of ``SHIPPED``) or of a model file
    (``save_model``'s, or a training checkpoint's weights), in eval mode.

    Loaded once per process and file version: later calls give the same network (a solve's
    ``runtime_s`` excludes loading), so a caller that trains it trains a copy
    (``copy.deepcopy``).
    """
    if str(name_or_path) in SHIPPED:
        path = Path(str(resources.files("halo_vrp.allocator") / "weights" / f"{name_or_path}.pt"))
    else:
        path = Path(name_or_path)
    if not path.is_file():
        raise HaloError(f"no model checkpoint at {path}")
    version = path.stat()
    return _load(str(path), version.st_mtime_ns, version.st_size)


@functools.lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int, size: int) -> HaloNet:
    """``load_network`` of one file version (its modification time and size key the cache)."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several types for unreadable files
        raise HaloError(
            f"cannot read model checkpoint {path}: not a torch checkpoint ({type(err).__name__})"
        ) from None
    if isinstance(data, dict) and "model" in data and "format" not in data:
        data = data["model"]  # a training checkpoint
    return model_from_checkpoint(data, path)


def zeroed(model: HaloNet) -> HaloNet:
    """A copy of ``model`` with its learned compatibility zeroed (the query projection and the
    pair term set to 0): its scores are then the angular prior's alone. The ablation
    benchmarks decode it beside the trained network to show what training adds."""
    copy = type(model)(model.config)
    copy.load_state_dict(model.state_dict())
    with torch.no_grad():
        copy.w_q.weight.zero_()  # no query, no learned compatibility
        if copy.pair is not None:
            copy.pair[-1].weight.zero_()
            copy.pair[-1].bias.zero_()
    return copy
