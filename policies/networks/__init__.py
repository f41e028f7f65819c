"""Trunk networks (MLP, SimBaV2) and output heads."""

from policies.networks.heads import GaussianHead, ValueHead
from policies.networks.mlp import MLPTrunk
from policies.networks.simbav2 import SimBaV2Trunk
from policies.networks.trunk import Trunk, build_trunk

__all__ = ["GaussianHead", "MLPTrunk", "SimBaV2Trunk", "Trunk", "ValueHead", "build_trunk"]
