"""The environment protocol the trainer consumes (batched, tensor in / tensor out)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from torch import Tensor


@dataclass
class Obs:
    """Observations of all envs: actor and critic groups, each {name: (N, dim)} float32."""

    actor: dict[str, Tensor]
    critic: dict[str, Tensor]


@runtime_checkable
class VecEnv(Protocol):
    """N worlds stepped together; finished worlds are reset inside `step`.

    step(actions (N, A)) -> (obs, reward (N,), terminated (N,) bool, truncated (N,) bool, info)
      obs: post-reset observations.
      info["final_critic_obs"]: {name: (N, dim)} critic obs of the pre-reset state, for all
        envs (the trainer bootstraps time-outs from the rows of truncated envs).
      info["episode"]: {term: float} per-episode means over episodes finished this step
        (reward terms, length), possibly empty — logged as-is.
    """

    num_envs: int
    num_actions: int
    actor_obs_dims: dict[str, int]
    critic_obs_dims: dict[str, int]

    def reset(self) -> Obs: ...

    def step(self, actions: Tensor) -> tuple[Obs, Tensor, Tensor, Tensor, dict[str, Any]]: ...


@runtime_checkable
class StatefulEnv(Protocol):
    """Optional: an env whose full state can be checkpointed (exact resume)."""

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: dict[str, Any]) -> None: ...
