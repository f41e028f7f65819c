"""ONNX export of the deterministic actor, observation normalisation baked in."""

from __future__ import annotations

import copy
import json
import logging
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from policies.actor_critic import ActorCritic

log = logging.getLogger(__name__)


class DeterministicActor(nn.Module):
    """Raw actor observation groups (positional, in `groups` order, each (N, d_g)) -> actions (N, A)."""

    def __init__(self, model: ActorCritic) -> None:
        super().__init__()
        self.groups = list(model.actor_groups)
        self.normalizer = model.actor_normalizer
        self.actor = model.actor

    def forward(self, *obs: Tensor) -> Tensor:
        mean, _ = self.actor(self.normalizer(dict(zip(self.groups, obs, strict=True))))
        return mean


@contextmanager
def _exporter_messages_to_debug() -> Iterator[None]:
    """Route what the ONNX exporter says while it runs to this module's logger at DEBUG.

    torch's exporter emits notes that are not about this actor: Python warnings from torch internals
    (a deprecated ``LeafSpec`` check, a dynamic-axis rename when several inputs share the ``batch``
    dimension, as ours do by design) and ``torch.onnx`` log records that torchvision's operators are
    not registered (this project does not use torchvision). ``weave -v`` shows them.
    """
    class _Forward(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            log.debug("torch.onnx: %s", record.getMessage())

    lg = logging.getLogger("torch.onnx")  # torch gives it a stderr handler of its own, not propagating
    handlers, propagate = lg.handlers[:], lg.propagate
    lg.handlers, lg.propagate = [_Forward()], False
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        for w in caught:
            log.debug("torch.onnx: %s: %s", w.category.__name__, w.message)
    finally:
        lg.handlers, lg.propagate = handlers, propagate


def export_actor_onnx(
    model: ActorCritic,
    path: str | os.PathLike,
    metadata: dict[str, Any] | None = None,
    opset: int = 18,
    dynamo: bool = True,
) -> Path:
    """Write the deterministic actor to `path` as float32 ONNX.

    Inputs: one per actor observation group, named after it, shape (batch, d_g), raw
    (un-normalised) observations. Output: "actions" (batch, A).
    metadata: caller's entries (e.g. joint order, action scale, PD gains, observation
    layout); non-string values are stored as JSON. "actor_obs_groups" ({name: dim}, in
    input order) and "num_actions" are always added.
    dynamo: use the torch.export-based exporter (needs onnxscript; ~5 s); False uses the
    legacy TorchScript exporter (deprecated since torch 2.9, faster).
    """
    import onnx

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    wrapper = DeterministicActor(copy.deepcopy(model).cpu()).eval().float()  # exported on the CPU, any device
    names = wrapper.groups
    example = tuple(torch.zeros(2, model.actor_groups[g]) for g in names)
    with torch.no_grad(), _exporter_messages_to_debug():
        if dynamo:
            batch = torch.export.Dim("batch")
            torch.onnx.export(
                wrapper, example, str(path), input_names=names, output_names=["actions"],
                dynamic_shapes=(tuple({0: batch} for _ in names),), opset_version=opset, dynamo=True, verbose=False,
            )
        else:
            torch.onnx.export(
                wrapper, example, str(path), input_names=names, output_names=["actions"],
                dynamic_axes={**{g: {0: "batch"} for g in names}, "actions": {0: "batch"}},
                opset_version=opset, dynamo=False,
            )
    proto = onnx.load(str(path))
    entries = {"actor_obs_groups": {g: model.actor_groups[g] for g in names}, "num_actions": model.num_actions}
    entries.update(metadata or {})
    for key, value in entries.items():
        prop = proto.metadata_props.add()
        prop.key = key
        prop.value = value if isinstance(value, str) else json.dumps(value)
    onnx.checker.check_model(proto)
    onnx.save(proto, str(path))
    log.info("exported actor to %s", path)
    return path
