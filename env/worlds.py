"""Which world simulates what: objects assigned to worlds, the physics backend that steps them, torch threads."""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
import torch

from env.backend import Backend
from env.references import ReferenceBank

__all__ = ["assign_objects", "make_backend", "torch_threads"]

log = logging.getLogger(__name__)

F = TypeVar("F", bound=Callable[..., Any])


def torch_threads(method: F) -> F:
    """Run ``method`` with ``cfg.torch_threads`` torch intra-op threads (restored afterwards)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        want = self.cfg.torch_threads
        if want is None:
            return method(self, *args, **kwargs)
        prev = torch.get_num_threads()
        torch.set_num_threads(want)
        try:
            return method(self, *args, **kwargs)
        finally:
            torch.set_num_threads(prev)

    return wrapper  # type: ignore[return-value]


def assign_objects(bank: ReferenceBank, num_worlds: int) -> list[str]:
    """Object of each world: proportional to each object's reference frames, at least one world each
    when ``num_worlds`` allows (largest remainders; ties by name)."""
    frames: dict[str, int] = {}
    for o, n in zip(bank.objects, bank.length.tolist()):
        frames[o] = frames.get(o, 0) + int(n)
    objs = sorted(frames, key=lambda o: (-frames[o], o))
    if num_worlds < len(objs):
        log.warning("%d worlds for %d objects: objects %s get no world", num_worlds, len(objs), objs[num_worlds:])
        objs = objs[:num_worlds]
    total = sum(frames[o] for o in objs)
    base = dict.fromkeys(objs, 1)
    rest = num_worlds - len(objs)
    want = {o: rest * frames[o] / total for o in objs}
    for o in objs:
        base[o] += int(np.floor(want[o]))
    left = num_worlds - sum(base.values())
    for o in sorted(objs, key=lambda o: (-(want[o] - np.floor(want[o])), o))[:left]:
        base[o] += 1
    return [o for o in sorted(objs) for _ in range(base[o])]


def make_backend(kind: str, world_objects: Sequence[str], threads: int = 2, cuda_graphs: bool = True) -> Backend:
    """The physics backend ``kind`` for these worlds (``threads``: CPU pool size; ``cuda_graphs``:
    whether the warp backend may capture CUDA graphs on a GPU)."""
    if kind == "cpu":
        from env.cpu import CpuBackend

        return CpuBackend(world_objects, threads=threads)
    if kind == "warp":
        from env.warp import WarpBackend  # optional extra: mujoco_warp

        return WarpBackend(world_objects, graph=None if cuda_graphs else False)
    raise ValueError(f"unknown backend {kind!r} (cpu | warp)")
