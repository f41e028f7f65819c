"""Plain ELU multilayer perceptron trunk."""

from __future__ import annotations

from torch import Tensor, nn


class MLPTrunk(nn.Module):
    """(N, in_dim) -> (N, hidden): `embed` (first layer) then `blocks` hidden layers, all ELU.

    The split into `embed` and `blocks` names the parameter roles used by the optimiser
    split: the first layer goes to AdamW, the hidden layers' weights to Muon.
    """

    def __init__(self, in_dim: int, hidden: int, blocks: int) -> None:
        super().__init__()
        self.embed = nn.Sequential(nn.Linear(in_dim, hidden), nn.ELU())
        self.blocks = nn.ModuleList(nn.Sequential(nn.Linear(hidden, hidden), nn.ELU()) for _ in range(blocks))
        self.out_dim = hidden

    def forward(self, x: Tensor) -> Tensor:
        x = self.embed(x)
        for block in self.blocks:
            x = block(x)
        return x

    def renormalize_(self) -> None:
        """No weight constraint for the MLP."""
