"""Running mean/variance normalisation of observation groups (and of value targets)."""

from __future__ import annotations

import torch
from torch import Tensor, nn


class RunningNormalizer(nn.Module):
    """Normalises (N, dim) inputs with running statistics: (x - mean) / (sqrt(var) + eps).

    Statistics are merged batch-wise (Chan et al.) in float64 and kept as float32 buffers,
    so they live in `state_dict` and are baked into exported graphs. They change only
    through `update`; `forward` never updates them.
    """

    def __init__(self, dim: int, eps: float = 1e-2, clip: float | None = None) -> None:
        super().__init__()
        self.eps = eps
        self.clip = clip
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))

    @torch.no_grad()
    def update(self, x: Tensor) -> None:
        """Merge the statistics of a batch x of shape (N, dim) (or (..., dim))."""
        x = x.reshape(-1, self.mean.shape[0]).to(torch.float64)
        n = x.shape[0]
        if n == 0:
            return
        batch_mean = x.mean(0)
        batch_var = x.var(0, unbiased=False)
        count = self.count.item()
        if count == 0:
            mean, var = batch_mean, batch_var
        else:
            total = count + n
            delta = batch_mean - self.mean.to(torch.float64)
            mean = self.mean.to(torch.float64) + delta * (n / total)
            m2 = self.var.to(torch.float64) * count + batch_var * n + delta.square() * (count * n / total)
            var = m2 / total
        self.mean.copy_(mean)
        self.var.copy_(var)
        self.count.add_(n)

    def forward(self, x: Tensor) -> Tensor:
        y = (x - self.mean) / (torch.sqrt(self.var) + self.eps)
        if self.clip is not None:
            y = y.clamp(-self.clip, self.clip)
        return y

    def denormalize(self, y: Tensor) -> Tensor:
        """Inverse of `forward` (without clipping)."""
        return y * (torch.sqrt(self.var) + self.eps) + self.mean


class GroupNormalizer(nn.Module):
    """One `RunningNormalizer` per observation group; maps dict[str, (N, d_g)] to the same."""

    def __init__(self, groups: dict[str, int], clip: float | None = 10.0, enabled: bool = True) -> None:
        super().__init__()
        self.enabled = enabled
        self.norms = nn.ModuleDict({name: RunningNormalizer(dim, clip=clip) for name, dim in groups.items()})

    @torch.no_grad()
    def update(self, obs: dict[str, Tensor]) -> None:
        if self.enabled:
            for name, norm in self.norms.items():
                norm.update(obs[name])

    def forward(self, obs: dict[str, Tensor]) -> dict[str, Tensor]:
        if not self.enabled:
            return {name: obs[name] for name in self.norms}
        return {name: norm(obs[name]) for name, norm in self.norms.items()}
