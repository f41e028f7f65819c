"""Mass properties of objects: centre of mass and principal inertia.

All quantities are in the OBJECT frame: ``com`` (m), principal moments
``diag`` (kg·m²) and the orientation ``quat`` (w, x, y, z) of the principal
axes, i.e. exactly MuJoCo's body ``ipos``/``iquat``/``inertia``.

- :func:`solid_from_primitives`: uniform (or per-primitive relative) density
  over the primitives' volume with the given total mass; analytic per primitive. Where primitives overlap
  the overlap is counted twice (the spec's primitives are designed to overlap
  only at small joints, so this shifts the inertia by well under 1 %).
- :func:`shell_from_primitives`: the mass spread uniformly over the boundary
  of the union (a thin-walled object such as a cardboard box); estimated from
  a fixed, seeded set of area-uniform surface samples (relative error ~0.3 %).
- :func:`solid_from_mesh`: uniform density inside a watertight mesh (trimesh).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from models.geometry.primitives import Primitive
from models.geometry.union import union_sample_surface
from spatial.transforms import mat_to_quat, quat_to_mat

__all__ = ["Inertia", "solid_from_primitives", "shell_from_primitives", "solid_from_mesh"]


@dataclass(frozen=True)
class Inertia:
    """Centre of mass and principal inertia in the object frame (MuJoCo body inertial)."""

    com: tuple[float, float, float]
    diag: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_tensor(cls, com: ArrayLike, tensor: ArrayLike) -> Inertia:
        """Principal decomposition of a 3×3 inertia tensor about ``com``."""
        t = np.asarray(tensor, dtype=np.float64)
        t = 0.5 * (t + t.T)
        w, v = np.linalg.eigh(t)
        if np.linalg.det(v) < 0.0:
            v[:, 2] *= -1.0
        w = np.maximum(w, 1e-12)
        return cls(
            tuple(float(x) for x in np.asarray(com)),
            tuple(float(x) for x in w),
            tuple(float(x) for x in mat_to_quat(v)),
        )

    def tensor(self) -> np.ndarray:
        """3×3 inertia tensor about the COM, object-frame axes (kg·m²)."""
        r = quat_to_mat(np.asarray(self.quat))
        return r @ np.diag(self.diag) @ r.T


def _local_solid(prim: Primitive, m: float) -> np.ndarray:
    """Inertia tensor of a solid primitive about its centre, primitive axes."""
    s = prim.size
    if prim.kind == "box":
        x, y, z = (v * v for v in s)
        return np.diag([m / 3.0 * (y + z), m / 3.0 * (x + z), m / 3.0 * (x + y)])
    if prim.kind == "sphere":
        return np.eye(3) * 0.4 * m * s[0] ** 2
    r, hl = s
    if prim.kind == "cylinder":
        perp = m * (r * r / 4.0 + hl * hl / 3.0)
        return np.diag([perp, perp, 0.5 * m * r * r])
    # capsule: cylinder part plus two hemispheres (parallel-axis shifted)
    vc = math.pi * r * r * 2.0 * hl
    vs = 4.0 / 3.0 * math.pi * r**3
    mc = m * vc / (vc + vs)
    ms = m - mc
    perp = mc * (r * r / 4.0 + hl * hl / 3.0) + ms * (0.4 * r * r + hl * hl + 0.75 * r * hl)
    axial = 0.5 * mc * r * r + 0.4 * ms * r * r
    return np.diag([perp, perp, axial])


def _shift(tensor: np.ndarray, m: float, d: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: tensor about a point displaced by ``d`` from the COM."""
    return tensor + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))


def solid_from_primitives(
    prims: tuple[Primitive, ...] | list[Primitive], mass: float, density_scale: ArrayLike | None = None
) -> Inertia:
    """Solid inertia of a set of primitives with total ``mass`` (kg).

    Density is uniform, or proportional to ``density_scale`` (one relative
    density per primitive): primitive ``i`` gets ``mass · V_i s_i / Σ V_j s_j``.
    """
    vols = np.array([p.volume for p in prims])
    if density_scale is not None:
        vols = vols * np.asarray(density_scale, dtype=np.float64)
    masses = mass * vols / vols.sum()
    centers = np.array([p.pos for p in prims])
    com = masses @ centers / mass
    total = np.zeros((3, 3))
    for p, m, c in zip(prims, masses, centers, strict=False):
        r = p.rotation
        total += _shift(r @ _local_solid(p, float(m)) @ r.T, float(m), c - com)
    return Inertia.from_tensor(com, total)


def shell_from_primitives(
    prims: tuple[Primitive, ...] | list[Primitive], mass: float, n: int = 200_000, seed: int = 0
) -> Inertia:
    """Thin-shell inertia: ``mass`` spread uniformly over the union's surface."""
    pts, _ = union_sample_surface(prims, n, np.random.default_rng(seed))
    com = pts.mean(axis=0)
    r = pts - com
    w = mass / n
    tensor = w * (np.sum(r * r) * np.eye(3) - r.T @ r)
    return Inertia.from_tensor(com, tensor)


def solid_from_mesh(mesh: trimesh.Trimesh, mass: float) -> Inertia:
    """Uniform-density inertia of a watertight mesh with total ``mass`` (kg)."""
    if not mesh.is_watertight or mesh.volume <= 0.0:
        raise ValueError("solid_from_mesh needs a watertight mesh with positive volume")
    props = trimesh.triangles.mass_properties(mesh.triangles, density=mass / mesh.volume, skip_inertia=False)
    return Inertia.from_tensor(props["center_mass"], props["inertia"])
