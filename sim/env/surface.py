"""Batched object-surface queries in torch for many worlds with different objects.

Each object's signed distance and outward normal are sampled once on a regular
grid (:class:`sim.geometry.sdf.SDFGrid`, object frame, from the exact SDF) and
all grids are flattened into one buffer, so one trilinear gather answers the
queries of every world whatever its object. Queries outside an object's grid
are answered at the nearest grid point ``q`` and extended: ``sdf(p) ≈ sdf(q) +
‖p − q‖`` (an upper bound), closest point and normal those of ``q``. With the
default 1 cm spacing the interpolated distance is within a few millimetres of
the exact one near the surface (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import torch
from torch import Tensor

from sim import objects
from sim.geometry.sdf import ObjectSDF

__all__ = ["SurfaceGrids"]


@lru_cache(maxsize=32)
def _grid(name: str, spacing: float, padding: float):
    """One object's grid, built once per process (seconds for the larger objects)."""
    g = ObjectSDF(objects.get(name), "grid", grid_spacing=spacing, grid_padding=padding).grid
    assert g is not None
    return g


class SurfaceGrids:
    """Grids of the objects ``object_names``; query with per-world object indices into that tuple."""

    def __init__(self, object_names: Sequence[str], spacing: float = 0.01, padding: float = 0.15) -> None:
        self.object_names = tuple(object_names)
        vals, nrms, origin, shape, offset = [], [], [], [], [0]
        for name in self.object_names:
            g = _grid(name, float(spacing), float(padding))
            vals.append(torch.from_numpy(np.ascontiguousarray(g.values.reshape(-1))))
            nrms.append(torch.from_numpy(np.ascontiguousarray(g.normals.reshape(-1, 3))))
            origin.append(torch.tensor(g.origin, dtype=torch.float32))
            shape.append(torch.tensor(g.values.shape, dtype=torch.long))
            offset.append(offset[-1] + g.values.size)
        self.spacing = float(spacing)
        self.values = torch.cat(vals).float()
        self.normals = torch.cat(nrms).float()
        self.origin = torch.stack(origin)
        self.shape = torch.stack(shape)
        self.offset = torch.tensor(offset[:-1], dtype=torch.long)

    def to(self, device: torch.device | str) -> SurfaceGrids:
        """Move the grids to ``device`` (in place); returns self."""
        for k in ("values", "normals", "origin", "shape", "offset"):
            setattr(self, k, getattr(self, k).to(device))
        return self

    def query(self, obj: Tensor, points: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``(sdf (N, K), closest (N, K, 3), normal (N, K, 3))`` for ``points (N, K, 3)`` (object frames, m)
        of worlds with object indices ``obj (N,)``."""
        n, k, _ = points.shape
        o = self.origin.index_select(0, obj)[:, None, :]
        shp = self.shape.index_select(0, obj)[:, None, :]
        off = self.offset.index_select(0, obj)[:, None]
        p = points.float()
        u = (p - o) / self.spacing
        uc = torch.minimum(torch.clamp(u, min=0.0), (shp - 1).float())
        i0 = torch.minimum(uc.floor().long(), shp - 2)
        t = uc - i0.float()
        sy, sz = shp[..., 1] * shp[..., 2], shp[..., 2]
        sdf = torch.zeros(n, k, device=p.device)
        nrm = torch.zeros(n, k, 3, device=p.device)
        for dx in (0, 1):
            wx = t[..., 0] if dx else 1.0 - t[..., 0]
            for dy in (0, 1):
                wy = t[..., 1] if dy else 1.0 - t[..., 1]
                for dz in (0, 1):
                    wz = t[..., 2] if dz else 1.0 - t[..., 2]
                    w = wx * wy * wz
                    flat = off + (i0[..., 0] + dx) * sy + (i0[..., 1] + dy) * sz + (i0[..., 2] + dz)
                    fl = flat.reshape(-1)
                    sdf = sdf + w * self.values.index_select(0, fl).view(n, k)
                    nrm = nrm + w[..., None] * self.normals.index_select(0, fl).view(n, k, 3)
        nrm = nrm / torch.linalg.vector_norm(nrm, dim=-1, keepdim=True).clamp_min(1e-9)
        q = o + uc * self.spacing
        closest = q - sdf[..., None] * nrm
        sdf = sdf + torch.linalg.vector_norm(p - q, dim=-1)
        return sdf, closest, nrm
