"""Optimisers: Muon for hidden 2-D weight matrices, AdamW for everything else.

The split is by parameter role, decided in one place: `parameter_role`.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import nn

from policies.config import PPOConfig

Role = Literal["hidden", "embed", "encoder", "head", "scaler", "bias", "log_std", "other"]


def parameter_role(name: str, param: torch.Tensor) -> Role:
    """Role of a parameter of an `ActorCritic`, from its qualified name.

    hidden:  2-D weights inside a trunk's `blocks` (MLP hidden layers, SimBaV2 W1/W2)
    embed:   the trunk's first layer (MLP first Linear, SimBaV2 HyperEmbedder weight)
    encoder: per-observation-group encoders
    head:    action mean / value output layers
    scaler:  SimBaV2 scalers (incl. the LERP alpha)
    bias, log_std, other: as named
    """
    leaf = name.rsplit(".", 1)[-1]
    if leaf == "log_std":
        return "log_std"
    if leaf == "bias":
        return "bias"
    if leaf == "scaler":
        return "scaler"
    parts = name.split(".")
    if "encoder" in parts:
        return "encoder"
    if "head" in parts:
        return "head"
    if "trunk" in parts and "embed" in parts:
        return "embed"
    if "trunk" in parts and "blocks" in parts and param.ndim == 2:
        return "hidden"
    return "other"


def split_parameters(model: nn.Module) -> tuple[list[tuple[str, nn.Parameter]], list[tuple[str, nn.Parameter]]]:
    """(muon, adamw) lists of (name, parameter): only role "hidden" goes to Muon."""
    muon, adamw = [], []
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        (muon if parameter_role(name, p) == "hidden" else adamw).append((name, p))
    return muon, adamw


def build_optimizers(model: nn.Module, cfg: PPOConfig) -> list[torch.optim.Optimizer]:
    """cfg.optimizer == "muon": [Muon(hidden), AdamW(rest)]; "adamw": [AdamW(all)].

    Each param group carries `lr_scale`; its lr is always `base_lr * lr_scale`
    (see `set_learning_rate`).
    """
    if cfg.optimizer == "adamw":
        muon_params, adamw_params = [], list(model.named_parameters())
    elif cfg.optimizer == "muon":
        muon_params, adamw_params = split_parameters(model)
    else:
        raise ValueError(f"unknown optimizer {cfg.optimizer!r}")
    optimizers: list[torch.optim.Optimizer] = []
    if muon_params:
        optimizers.append(
            torch.optim.Muon(
                [{"params": [p for _, p in muon_params], "lr_scale": cfg.muon_lr_scale}],
                lr=cfg.learning_rate * cfg.muon_lr_scale,
                weight_decay=cfg.weight_decay,
                momentum=cfg.muon_momentum,
                nesterov=True,
                ns_steps=cfg.muon_ns_steps,
                adjust_lr_fn="original",
            )
        )
    optimizers.append(
        torch.optim.AdamW(
            [{"params": [p for _, p in adamw_params], "lr_scale": 1.0}],
            lr=cfg.learning_rate,
            betas=cfg.adam_betas,
            weight_decay=cfg.weight_decay,
            foreach=True,
        )
    )
    return optimizers


def set_learning_rate(optimizers: list[torch.optim.Optimizer], base_lr: float) -> None:
    """Set every param group's lr to `base_lr * lr_scale`."""
    for opt in optimizers:
        for group in opt.param_groups:
            group["lr"] = base_lr * group.get("lr_scale", 1.0)


def adaptive_lr(lr: float, kl: float, desired_kl: float, min_lr: float = 1e-5, max_lr: float = 1e-2) -> float:
    """rsl_rl's KL-adaptive schedule: kl > 2*target -> lr/1.5; 0 < kl < target/2 -> lr*1.5; clamped."""
    if kl > 2.0 * desired_kl:
        return max(min_lr, lr / 1.5)
    if 0.0 < kl < desired_kl / 2.0:
        return min(max_lr, lr * 1.5)
    return lr
