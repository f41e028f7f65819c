"""Trunk protocol and factory."""

from __future__ import annotations

from typing import Protocol

from torch import Tensor, nn

from policies.config import NetworkConfig
from policies.networks.mlp import MLPTrunk
from policies.networks.simbav2 import SimBaV2Trunk


class Trunk(Protocol):
    """A network (N, in_dim) -> (N, out_dim) with a weight constraint hook."""

    out_dim: int

    def __call__(self, x: Tensor) -> Tensor: ...

    def renormalize_(self) -> None: ...


def build_trunk(in_dim: int, cfg: NetworkConfig) -> nn.Module:
    """The trunk named by `cfg.kind`."""
    if cfg.kind == "mlp":
        return MLPTrunk(in_dim, cfg.hidden, cfg.blocks)
    if cfg.kind == "simbav2":
        return SimBaV2Trunk(in_dim, cfg.hidden, cfg.blocks, cfg.expansion, cfg.embed_shift)
    raise ValueError(f"unknown network kind {cfg.kind!r}")
