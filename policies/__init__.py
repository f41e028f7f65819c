"""Learning: networks (MLP, SimBaV2), PPO with an asymmetric actor-critic, Muon + AdamW,
checkpoints, ONNX export.

Knows nothing of MuJoCo: consumes and returns tensors (see `policies.env.VecEnv`).
"""

from policies.actor_critic import ActorCritic
from policies.config import (
    ActorCriticConfig,
    NetworkConfig,
    PPOConfig,
    TrainerConfig,
    ablation_config,
    default_actor_critic,
)
from policies.env import Obs, StatefulEnv, VecEnv
from policies.optim import build_optimizers, parameter_role, split_parameters
from policies.ppo import PPO
from policies.trainer import Trainer

__all__ = [
    "PPO",
    "ActorCritic",
    "ActorCriticConfig",
    "NetworkConfig",
    "Obs",
    "PPOConfig",
    "StatefulEnv",
    "Trainer",
    "TrainerConfig",
    "VecEnv",
    "ablation_config",
    "build_optimizers",
    "default_actor_critic",
    "parameter_role",
    "split_parameters",
]
