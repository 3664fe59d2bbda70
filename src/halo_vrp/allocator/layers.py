"""Dense graph layers of the HALO network: GIN and (dynamic) graph attention.

The graphs are dense boolean adjacency masks (``halo_vrp.allocator.graph``), so every layer is a few
batched matrix products.
"""

from __future__ import annotations

import math

import torch
from torch import nn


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
    (B, D, S, e) or None -> (B, D, d); the sources, ``adj`` and ``edge`` may have batch 1 (one
    graph's tasks heard by several copies of its robots). Destinations without sources get
    ``b``.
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
        xs = self.w_s(h_src).view(h_src.shape[0], ns, self.h, self.c)
        xd = self.w_d(h_dst).view(b, nd, self.h, self.c)
        xe = None
        if self.w_e is not None and edge is not None:
            xe = self.w_e(edge).view(edge.shape[0], nd, ns, self.h, self.c)
        if self.dynamic:
            # z (B, D, S, H, c) is the network's largest tensor: built once and updated in place
            # (the product with the attention vector too, where no gradient needs z), the same
            # values as building each step anew, whose fresh allocations were half the time
            z = xd[:, :, None] + xs[:, None]
            if xe is not None:
                z += xe
            z = nn.functional.leaky_relu_(z, 0.2)
            z = z.mul_(self.att) if not torch.is_grad_enabled() else z * self.att
            e = z.sum(-1)  # (B, D, S, H)
        else:
            e = (xd * self.att_d).sum(-1)[:, :, None] + (xs * self.att).sum(-1)[:, None]
            if xe is not None:
                e = e + (xe * self.att).sum(-1)
            e = nn.functional.leaky_relu(e, 0.2)
        alpha = _masked_softmax(e, adj[..., None], dim=2)
        out = torch.einsum("bdsh,bshc->bdhc", alpha, xs).reshape(b, nd, self.h * self.c)
        return out + self.bias
