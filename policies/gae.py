"""Generalised advantage estimation with separate termination and truncation."""

from __future__ import annotations

import torch
from torch import Tensor


def compute_gae(
    rewards: Tensor,
    values: Tensor,
    terminated: Tensor,
    truncated: Tensor,
    last_values: Tensor,
    final_values: Tensor,
    gamma: float = 0.99,
    lam: float = 0.95,
) -> tuple[Tensor, Tensor]:
    """Advantages and returns, both (T, N) float32.

    rewards, values: (T, N); values[t] = V(s_t).
    terminated, truncated: (T, N) bool, flags of the transition s_t -> s_{t+1}.
    last_values: (N,) V(s_T) of the observation after the last step (post-reset).
    final_values: (T, N) V of the pre-reset final state, used where truncated[t]
        (a time-out bootstraps: the episode did not end, the reference did).
    A terminated step bootstraps nothing; either flag cuts the GAE trace, since the
    next stored observation belongs to a new episode.
    """
    T = rewards.shape[0]
    rewards, values = rewards.float(), values.float()
    terminated, truncated = terminated.bool(), truncated.bool()
    advantages = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(last_values, dtype=torch.float32)
    for t in reversed(range(T)):
        next_value = last_values.float() if t == T - 1 else values[t + 1]
        next_value = torch.where(truncated[t], final_values[t].float(), next_value)
        next_value = torch.where(terminated[t], torch.zeros_like(next_value), next_value)
        cont = (~(terminated[t] | truncated[t])).float()
        delta = rewards[t] + gamma * next_value - values[t]
        next_adv = delta + gamma * lam * cont * next_adv
        advantages[t] = next_adv
    return advantages, advantages + values
