"""A generic deterministic rollout over a `VecEnv`."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from policies.env import VecEnv

Policy = Callable[[dict[str, Tensor]], Tensor]


@torch.no_grad()
def rollout(env: VecEnv, policy: Policy, steps: int) -> dict[str, float]:
    """Run `policy` (raw actor obs dict -> actions (N, A)) for `steps` steps from a reset.

    Returns mean reward per step, number of finished episodes, their mean return and length
    (NaN if none finished) and the fraction of finished episodes that were terminated.
    """
    obs = env.reset()
    n = env.num_envs
    ep_ret, ep_len = torch.zeros(n), torch.zeros(n)
    returns: list[float] = []
    lengths: list[float] = []
    terminations = 0
    total_reward = 0.0
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(policy(obs.actor))
        total_reward += reward.sum().item()
        ep_ret += reward
        ep_len += 1
        done = terminated.bool() | truncated.bool()
        if done.any():
            returns += ep_ret[done].tolist()
            lengths += ep_len[done].tolist()
            terminations += int(terminated.bool().sum())
            ep_ret[done] = 0.0
            ep_len[done] = 0.0
    nan = float("nan")
    return {
        "mean_reward": total_reward / (steps * n),
        "episodes": float(len(returns)),
        "episode_return": sum(returns) / len(returns) if returns else nan,
        "episode_length": sum(lengths) / len(lengths) if lengths else nan,
        "termination_rate": terminations / len(returns) if returns else nan,
    }
