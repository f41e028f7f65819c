"""SimBaV2 (Lee et al. 2025, "Hyperspherical Normalization for Scalable Deep RL").

Follows the official implementation:
- `HyperDense`: bias-free linear, orthogonal init, each output unit's weight row is
  re-projected to unit L2 norm after every optimiser step (`renormalize_`).
- `Scaler`: a learnable vector stored as `scale * 1` and applied as `s * (init / scale) * x`,
  so its effective initial value is `init` while its optimisation step size is set by `scale`.
- `HyperEmbedder`: append a constant (3.0), L2-normalise, HyperDense, Scaler
  (init = scale = sqrt(2/h)), L2-normalise.
- `HyperLERPBlock`: x <- l2norm(x + alpha * (l2norm(W2 relu(s * W1 x)) - x)), W1 expands 4x,
  s init = scale = sqrt(2/h)/sqrt(4), alpha a Scaler with init 1/(L+1), scale 1/sqrt(h).
All activations between blocks lie on the unit hypersphere.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

EPS = 1e-8


def l2normalize(x: Tensor, eps: float = EPS) -> Tensor:
    """Project the last axis onto the unit sphere."""
    return F.normalize(x, dim=-1, eps=eps)


class HyperDense(nn.Linear):
    """Bias-free linear (in_dim -> out_dim) with orthogonal init and unit-norm weight rows."""

    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__(in_dim, out_dim, bias=False)
        nn.init.orthogonal_(self.weight, gain=1.0)
        self.renormalize_()

    @torch.no_grad()
    def renormalize_(self) -> None:
        """Re-project each output unit's weight row (along the input axis) to unit norm."""
        self.weight.copy_(F.normalize(self.weight, dim=1, eps=EPS))


class Scaler(nn.Module):
    """Learnable per-feature scale: y = s * (init / scale) * x with s initialised to scale * 1."""

    def __init__(self, dim: int, init: float, scale: float) -> None:
        super().__init__()
        self.init = init
        self.scale = scale
        self.scaler = nn.Parameter(torch.full((dim,), float(scale)))

    def effective(self) -> Tensor:
        """The multiplier actually applied, shape (dim,)."""
        return self.scaler * (self.init / self.scale)

    def forward(self, x: Tensor) -> Tensor:
        return self.effective() * x


class HyperEmbedder(nn.Module):
    """(N, in_dim) -> (N, hidden) on the unit sphere."""

    def __init__(self, in_dim: int, hidden: int, shift: float = 3.0) -> None:
        super().__init__()
        self.shift = shift
        self.w = HyperDense(in_dim + 1, hidden)
        s = math.sqrt(2.0 / hidden)
        self.scaler = Scaler(hidden, init=s, scale=s)

    def forward(self, x: Tensor) -> Tensor:
        x = torch.cat([x, torch.full_like(x[..., :1], self.shift)], dim=-1)
        x = l2normalize(x)
        x = self.scaler(self.w(x))
        return l2normalize(x)


class HyperMLP(nn.Module):
    """(N, hidden) -> (N, hidden) unit-norm: l2norm(W2 relu(s * W1 x))."""

    def __init__(self, hidden: int, inner: int, scaler_init: float, scaler_scale: float) -> None:
        super().__init__()
        self.w1 = HyperDense(hidden, inner)
        self.scaler = Scaler(inner, init=scaler_init, scale=scaler_scale)
        self.w2 = HyperDense(inner, hidden)

    def forward(self, x: Tensor) -> Tensor:
        x = F.relu(self.scaler(self.w1(x))) + EPS
        return l2normalize(self.w2(x))


class HyperLERPBlock(nn.Module):
    """Residual block on the sphere: x <- l2norm(x + alpha * (mlp(x) - x))."""

    def __init__(self, hidden: int, num_blocks: int, expansion: int = 4) -> None:
        super().__init__()
        s = math.sqrt(2.0 / hidden)
        self.mlp = HyperMLP(hidden, hidden * expansion, s / math.sqrt(expansion), s / math.sqrt(expansion))
        self.alpha = Scaler(hidden, init=1.0 / (num_blocks + 1), scale=1.0 / math.sqrt(hidden))

    def forward(self, x: Tensor) -> Tensor:
        return l2normalize(x + self.alpha(self.mlp(x) - x))


class SimBaV2Trunk(nn.Module):
    """(N, in_dim) -> (N, hidden) unit-norm features: HyperEmbedder then `blocks` LERP blocks."""

    def __init__(self, in_dim: int, hidden: int, blocks: int, expansion: int = 4, shift: float = 3.0) -> None:
        super().__init__()
        self.embed = HyperEmbedder(in_dim, hidden, shift)
        self.blocks = nn.ModuleList(HyperLERPBlock(hidden, blocks, expansion) for _ in range(blocks))
        self.out_dim = hidden

    def forward(self, x: Tensor) -> Tensor:
        x = self.embed(x)
        for block in self.blocks:
            x = block(x)
        return x

    @torch.no_grad()
    def renormalize_(self) -> None:
        """Re-project every HyperDense weight matrix; call after each optimiser step."""
        for m in self.modules():
            if isinstance(m, HyperDense):
                m.renormalize_()
