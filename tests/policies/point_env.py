"""A toy batched tensor env: a 2-D point that must track a target moving on a circle.

Follows `policies.env.VecEnv`; stateful (checkpointable) for the exact-resume test.
Actions (N, 2) are velocities clamped to [-1, 1] x `max_speed` m/s; dt 0.1 s.
Reward exp(-|p - target|^2 / 0.25); terminated when |p| > 3 m; truncated after `horizon` steps.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from policies.env import Obs


class PointEnv:
    actor_obs_dims = {"rel": 2, "target_vel": 2}
    critic_obs_dims = {"rel": 2, "state": 5}
    num_actions = 2

    def __init__(self, num_envs: int = 64, horizon: int = 50, seed: int = 0, max_speed: float = 2.0) -> None:
        self.num_envs = num_envs
        self.horizon = horizon
        self.dt, self.omega, self.max_speed = 0.1, 0.5, max_speed
        self.gen = torch.Generator().manual_seed(seed)
        self.pos = torch.zeros(num_envs, 2)
        self.phase = torch.zeros(num_envs)
        self.t = torch.zeros(num_envs, dtype=torch.long)

    def _reset_rows(self, rows: Tensor) -> None:
        k = int(rows.sum())
        if k:
            self.pos[rows] = (torch.rand(k, 2, generator=self.gen) * 3.0 - 1.5)
            self.phase[rows] = torch.rand(k, generator=self.gen) * 2 * math.pi
            self.t[rows] = 0

    def _target(self) -> tuple[Tensor, Tensor]:
        ang = self.phase + self.omega * self.dt * self.t
        target = torch.stack([ang.cos(), ang.sin()], -1)
        vel = self.omega * torch.stack([-ang.sin(), ang.cos()], -1)
        return target, vel

    def _obs(self) -> Obs:
        target, vel = self._target()
        rel = target - self.pos
        state = torch.cat([self.pos, target, (self.t.float() / self.horizon)[:, None]], -1)
        return Obs({"rel": rel, "target_vel": vel}, {"rel": rel.clone(), "state": state})

    def reset(self) -> Obs:
        self._reset_rows(torch.ones(self.num_envs, dtype=torch.bool))
        return self._obs()

    def step(self, actions: Tensor) -> tuple[Obs, Tensor, Tensor, Tensor, dict]:
        self.pos = self.pos + self.dt * self.max_speed * actions.clamp(-1, 1)
        self.t = self.t + 1
        target, _ = self._target()
        reward = torch.exp(-(self.pos - target).square().sum(-1) / 0.25)
        terminated = self.pos.norm(dim=-1) > 3.0
        truncated = (self.t >= self.horizon) & ~terminated
        final = self._obs().critic
        done = terminated | truncated
        info = {"final_critic_obs": final, "episode": {}}
        if done.any():
            info["episode"] = {"length": self.t[done].float().mean().item()}
        self._reset_rows(done)
        return self._obs(), reward, terminated, truncated, info

    def state_dict(self) -> dict:
        return {"pos": self.pos.clone(), "phase": self.phase.clone(), "t": self.t.clone(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.pos, self.phase, self.t = state["pos"].clone(), state["phase"].clone(), state["t"].clone()
        self.gen.set_state(state["gen"])
