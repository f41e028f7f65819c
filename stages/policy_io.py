"""Saving and loading tracking policies: weights, the exact model configuration, metadata.

Not a stage: the helpers ``train``, ``evaluate`` and ``export`` share (``stages``
never import each other's stage modules, but may share such a module). A policy
file is a ``torch.save`` of plain tensors and JSON-able values only, read back
with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import torch

from pipeline.stage import StageError
from policies.actor_critic import ActorCritic
from policies.config import ActorCriticConfig, NetworkConfig

__all__ = ["save_policy", "load_policy", "load_artifact_policy", "model_config_from_dict"]


def model_config_from_dict(d: dict[str, Any]) -> ActorCriticConfig:
    d = dict(d)
    return ActorCriticConfig(actor=NetworkConfig(**d.pop("actor")), critic=NetworkConfig(**d.pop("critic")), **d)


def save_policy(model: ActorCritic, path: Path, meta: dict[str, Any] | None = None) -> Path:
    """Write ``{"state_dict", "config" (JSON), "actor_groups", "critic_groups", "num_actions", "meta" (JSON)}``."""
    torch.save({
        "state_dict": model.state_dict(),
        "config": json.dumps(dataclasses.asdict(model.cfg)),
        "actor_groups": json.dumps(model.actor_groups),
        "critic_groups": json.dumps(model.critic_groups),
        "num_actions": int(model.num_actions),
        "meta": json.dumps(meta or {}),
    }, path)
    return path


def load_artifact_policy(art: Any, name: str) -> tuple[ActorCritic, dict[str, Any]]:
    """Load policy file ``name`` of a ``train`` artifact (local or remote store)."""
    with art.store.fs.open(f"{art.path}/{name}", "rb") as f:
        return load_policy(f, label=f"{art}/{name}")


def load_policy(path: Any, label: str | None = None) -> tuple[ActorCritic, dict[str, Any]]:
    """``(model in eval mode, meta)`` from a path or binary file object; raises :class:`StageError`
    naming the file when it is unusable."""
    label = label or str(path)
    try:
        blob = torch.load(path, weights_only=True, map_location="cpu")
        model = ActorCritic(json.loads(blob["actor_groups"]), json.loads(blob["critic_groups"]),
                            int(blob["num_actions"]), model_config_from_dict(json.loads(blob["config"])))
        model.load_state_dict(blob["state_dict"])
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as e:
        raise StageError(f"policy file {label}: cannot be loaded ({e})") from e
    return model.eval(), json.loads(blob.get("meta", "{}"))
