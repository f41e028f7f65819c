"""Output heads: Gaussian policy with state-independent log-std, scalar value."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


class GaussianHead(nn.Module):
    """features (N, in_dim) -> mean (N, A), std (A,) in action units.

    The mean layer is a plain affine map initialised small (gain 0.01) so the initial
    policy is centred; `log_std` is a free parameter per action.
    """

    def __init__(self, in_dim: int, num_actions: int, init_std: float = 1.0) -> None:
        super().__init__()
        self.mean = nn.Linear(in_dim, num_actions)
        nn.init.orthogonal_(self.mean.weight, gain=0.01)
        nn.init.zeros_(self.mean.bias)
        self.log_std = nn.Parameter(torch.full((num_actions,), math.log(init_std)))

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        return self.mean(x), self.log_std.exp()


class ValueHead(nn.Linear):
    """features (N, in_dim) -> value (N,) (in the value normaliser's units)."""

    def __init__(self, in_dim: int) -> None:
        super().__init__(in_dim, 1)
        nn.init.orthogonal_(self.weight, gain=1.0)
        nn.init.zeros_(self.bias)

    def forward(self, x: Tensor) -> Tensor:
        return super().forward(x).squeeze(-1)
