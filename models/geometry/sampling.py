"""Area-uniform surface samples of an object, for contact and force-closure work.

Points and outward unit normals are in the OBJECT frame (m). They are drawn
on the same geometry the object's signed distance uses (``sdf_source``):

- ``"primitives"``: on the exact primitive surfaces, rejecting samples that lie
  inside (or on) another primitive, so the union's boundary is sampled
  uniformly by area and every point has ``sdf == 0`` to rounding;
- ``"mesh"``: on the triangles of the watertight query mesh (face normals).

Deterministic for a given ``seed``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import trimesh
from numpy.typing import NDArray

from models.geometry.union import union_sample_surface

if TYPE_CHECKING:
    from models.objects.model import ObjectModel

__all__ = ["sample_surface"]


def sample_surface(obj: ObjectModel, n: int, seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``n`` area-uniform surface points ``(n, 3)`` and outward unit normals ``(n, 3)``."""
    if n < 0:
        raise ValueError(f"n must be non-negative, got {n}")
    if n == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    if obj.sdf_source == "primitives":
        return union_sample_surface(obj.primitives, n, np.random.default_rng(seed))
    mesh = obj.mesh
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts, dtype=np.float64), np.asarray(mesh.face_normals[face], dtype=np.float64)
