"""Deterministic episodes of a policy, one per world: the loop ``evaluate`` and ``export`` share.

Every world of an environment built with fixed ``world_refs`` and
``auto_reset`` off runs its reference from frame 0 with the policy's actions
until it terminates, is truncated at the end of its reference, or reaches
``max_steps``. The policy is any callable from the actor observation groups to
actions (`Policy`; for a trained actor-critic, its deterministic action, on the
environment's device). Results are gathered on the CPU whatever the
environment's device.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from torch import Tensor

from env.tracking import TrackingEnv

__all__ = ["EpisodeOutcome", "Policy", "Recorder", "run_episodes"]

#: ``policy(actor_obs {group: (N, d)}) -> actions (N, 41)``, on the environment's device
Policy = Callable[[dict[str, Tensor]], Tensor]

#: ``record(action (N, 41), pd_target (N, 41), rewards)``: called once after the reset (zero action, the
#: reference's first targets, ``rewards`` None) and after every step (with the env state of that step and its
#: weighted reward terms ``{term: (N,)}``, ``EnvConfig.rewards`` order)
Recorder = Callable[[Tensor, Tensor, "dict[str, Tensor] | None"], None]


@dataclass
class EpisodeOutcome:
    """Per world (CPU): ``end_t`` the frame the episode ended at, ``steps`` the steps it executed,
    ``success`` (truncated at the end of the reference, not terminated), ``reason`` (fired
    terminations joined by ``+``, ``nan``, ``end_of_reference`` or ``time_limit``), ``reward_sum``,
    ``error_mean`` (per-world mean of each ``TrackingEnv.tracking_errors`` term over the executed
    steps) and, with ``keep_rewards``, ``rewards`` (N, steps) with NaN after each episode's end."""

    end_t: Tensor
    steps: Tensor
    success: Tensor
    reason: list[str]
    reward_sum: Tensor
    error_mean: dict[str, Tensor]
    rewards: Tensor | None = field(default=None)


@torch.no_grad()
def run_episodes(env: TrackingEnv, policy: Policy, max_steps: int | None = None, *,
                 keep_rewards: bool = False, record: Recorder | None = None) -> EpisodeOutcome:
    n, b = env.num_envs, env.bank
    obs = env.reset()
    if record is not None:
        first = b.take("ctrl", b.rows(env.ref, env.t))
        record(torch.zeros(n, env.num_actions, device=env.device),
               torch.maximum(torch.minimum(first, env.ctrl_hi), env.ctrl_lo), None)
    alive = torch.ones(n, dtype=torch.bool)
    sums: dict[str, Tensor] = {}
    reward = torch.zeros(n, dtype=torch.float64)
    count = torch.zeros(n, dtype=torch.long)
    success = torch.zeros(n, dtype=torch.bool)
    end_t = torch.zeros(n, dtype=torch.long)
    reason = [""] * n
    trace: list[Tensor] = []
    limit = int(b.length.max()) if max_steps is None else max_steps
    for _ in range(limit):
        obs, r, term, trunc, info = env.step(policy(obs.actor))
        if record is not None:
            record(env.action, env.target, info["reward_terms"])
        r, term, trunc, t_now = r.cpu(), term.cpu(), trunc.cpu(), env.t.cpu()
        fired = {k: v.cpu() for k, v in info["terminations"].items()}
        nan = info["nan"].cpu()
        for k, v in env.tracking_errors().items():
            sums.setdefault(k, torch.zeros(n, dtype=torch.float64))
            sums[k] += torch.where(alive, v.cpu().double(), 0.0)
        reward += torch.where(alive, r.double(), 0.0)
        if keep_rewards:
            trace.append(torch.where(alive, r.double(), torch.nan))
        count += alive.long()
        done = alive & (term | trunc | (count >= limit))
        for i in torch.nonzero(done).flatten().tolist():
            end_t[i] = t_now[i]
            success[i] = bool(trunc[i] and not term[i])
            if term[i]:
                reason[i] = "+".join(k for k, v in fired.items() if bool(v[i])) or ("nan" if nan[i] else "")
            else:
                reason[i] = "end_of_reference" if trunc[i] else "time_limit"
        alive &= ~done
        if not alive.any():
            break
    steps = count.clamp(min=1)
    return EpisodeOutcome(end_t, count, success, reason, reward, {k: v / steps for k, v in sums.items()},
                          torch.stack(trace, dim=1) if keep_rewards else None)
