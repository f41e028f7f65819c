"""Collision primitives with exact, vectorised signed distance.

A :class:`Primitive` is one MuJoCo collision shape placed in the OBJECT frame.
Sizes follow MuJoCo's convention (half sizes, metres):

============  ==================  =========================================
kind          ``size``            local geometry (primitive frame)
============  ==================  =========================================
``box``       ``(hx, hy, hz)``    ``|x| <= hx, |y| <= hy, |z| <= hz``
``sphere``    ``(r,)``            ``|p| <= r``
``capsule``   ``(r, hl)``         points within ``r`` of the z segment ``[-hl, hl]``
``cylinder``  ``(r, hl)``         ``x² + y² <= r², |z| <= hl``
============  ==================  =========================================

``pos`` (m) and ``quat`` (w, x, y, z) place the primitive frame in the object
frame. Every query takes points ``(N, 3)`` in the object frame and returns
object-frame results. Signed distances are negative inside.

Unions of primitives (an object made of several) are queried in
:mod:`models.geometry.union`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from models.geometry.shapes import (
    box_query,
    box_sdf,
    box_surface,
    capsule_query,
    capsule_sdf,
    capsule_surface,
    cylinder_query,
    cylinder_sdf,
    cylinder_surface,
    sphere_query,
    sphere_sdf,
    sphere_surface,
)
from spatial.transforms import quat_normalize, quat_to_mat

__all__ = [
    "PrimitiveKind",
    "Primitive",
    "SIZE_LEN",
]

PrimitiveKind = Literal["box", "capsule", "cylinder", "sphere"]
SIZE_LEN: dict[str, int] = {"box": 3, "capsule": 2, "cylinder": 2, "sphere": 1}

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Primitive:
    """One collision primitive in the object frame (MuJoCo size convention).

    Attributes:
        kind: ``box``, ``capsule``, ``cylinder`` or ``sphere``.
        size: half sizes in metres, see the module table.
        pos: primitive-frame origin in the object frame (m).
        quat: primitive-frame orientation in the object frame, (w, x, y, z).
    """

    kind: PrimitiveKind
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    _rot: F64 = field(init=False, repr=False, compare=False)
    _rot_t: F64 = field(init=False, repr=False, compare=False)
    _identity: bool = field(init=False, repr=False, compare=False)
    _radius: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in SIZE_LEN:
            raise ValueError(f"unknown primitive kind {self.kind!r}; expected one of {sorted(SIZE_LEN)}")
        if len(self.size) != SIZE_LEN[self.kind]:
            raise ValueError(f"{self.kind} needs {SIZE_LEN[self.kind]} size values, got {len(self.size)}")
        if any(not (s > 0.0 and math.isfinite(s)) for s in self.size):
            raise ValueError(f"{self.kind} sizes must be positive and finite, got {self.size}")
        q = quat_normalize(np.asarray(self.quat, dtype=np.float64))
        object.__setattr__(self, "size", tuple(float(s) for s in self.size))
        object.__setattr__(self, "pos", tuple(float(x) for x in self.pos))
        object.__setattr__(self, "quat", tuple(float(x) for x in q))
        rot = quat_to_mat(np.asarray(self.quat))
        rot.setflags(write=False)
        object.__setattr__(self, "_rot", rot)
        rot_t = np.ascontiguousarray(rot.T)  # `x @ rot.T` on a transposed view is ~10x slower
        rot_t.setflags(write=False)
        object.__setattr__(self, "_rot_t", rot_t)
        object.__setattr__(self, "_identity", bool(np.allclose(rot, np.eye(3), atol=0.0, rtol=0.0)))
        object.__setattr__(self, "_radius", self._local_radius())

    def _local_radius(self) -> float:
        s = self.size
        if self.kind == "box":
            return math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2)
        if self.kind == "sphere":
            return s[0]
        if self.kind == "capsule":
            return s[0] + s[1]
        return math.hypot(s[0], s[1])

    @property
    def radius(self) -> float:
        """Radius (m) of the smallest sphere about ``pos`` enclosing the primitive."""
        return self._radius

    # ------------------------------------------------------------------ frames
    @property
    def rotation(self) -> F64:
        """3×3 rotation of the primitive frame in the object frame (read-only)."""
        return self._rot

    @property
    def transform(self) -> F64:
        """4×4 homogeneous transform, object frame from primitive frame."""
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.pos
        return t

    def to_local(self, points: ArrayLike) -> F64:
        """Object-frame points ``(N, 3)`` expressed in the primitive frame."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        local = p - np.asarray(self.pos)
        return local if self._identity else local @ self._rot

    # --------------------------------------------------------------- measures
    @property
    def volume(self) -> float:
        """Enclosed volume (m³)."""
        s = self.size
        if self.kind == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.kind == "sphere":
            return 4.0 / 3.0 * math.pi * s[0] ** 3
        if self.kind == "capsule":
            return math.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * math.pi * s[0] ** 3
        return math.pi * s[0] ** 2 * 2.0 * s[1]

    @property
    def area(self) -> float:
        """Surface area (m²)."""
        s = self.size
        if self.kind == "box":
            return 8.0 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])
        if self.kind == "sphere":
            return 4.0 * math.pi * s[0] ** 2
        if self.kind == "capsule":
            return 2.0 * math.pi * s[0] * 2.0 * s[1] + 4.0 * math.pi * s[0] ** 2
        return 2.0 * math.pi * s[0] * 2.0 * s[1] + 2.0 * math.pi * s[0] ** 2

    @property
    def min_feature(self) -> float:
        """Smallest full dimension (m): used to pick a meshing resolution."""
        s = self.size
        if self.kind == "box":
            return 2.0 * min(s)
        return 2.0 * s[0]

    def lowest_z(self, quat: ArrayLike = (1.0, 0.0, 0.0, 0.0), pos: ArrayLike = (0.0, 0.0, 0.0)) -> float:
        """Lowest world z of the primitive when the object frame is at ``pos, quat``."""
        rw = quat_to_mat(np.asarray(quat, dtype=np.float64))
        r = rw @ self.rotation
        c = rw @ np.asarray(self.pos) + np.asarray(pos, dtype=np.float64)
        s = self.size
        if self.kind == "box":
            return float(c[2] - np.sum(np.abs(r[2, :]) * np.asarray(s)))
        if self.kind == "sphere":
            return float(c[2] - s[0])
        az = r[2, 2]  # z component of the primitive axis in the world
        if self.kind == "capsule":
            return float(c[2] - s[1] * abs(az) - s[0])
        return float(c[2] - s[1] * abs(az) - s[0] * math.sqrt(max(0.0, 1.0 - az * az)))

    def aabb(self) -> F64:
        """Axis-aligned bounds ``(2, 3)`` in the object frame."""
        r = self.rotation
        s = self.size
        if self.kind == "box":
            ext = np.abs(r) @ np.asarray(s)
        elif self.kind == "sphere":
            ext = np.full(3, s[0])
        else:
            a = np.abs(r[:, 2])
            if self.kind == "capsule":
                ext = s[1] * a + s[0]
            else:
                ext = s[1] * a + s[0] * np.sqrt(np.maximum(0.0, 1.0 - a * a))
        c = np.asarray(self.pos)
        return np.stack([c - ext, c + ext])

    # ---------------------------------------------------------------- queries
    def query(self, points: ArrayLike) -> tuple[F64, F64, F64]:
        """Signed distance ``(N,)``, closest surface point ``(N, 3)`` and outward
        unit normal ``(N, 3)`` for object-frame points ``(N, 3)`` (metres).

        The normal is the outward surface normal at the closest point (equal to
        the SDF gradient away from the medial axis).
        """
        p = self.to_local(points)
        s = self.size
        if self.kind == "box":
            d, c, n = box_query(p, np.asarray(s))
        elif self.kind == "sphere":
            d, c, n = sphere_query(p, s[0])
        elif self.kind == "capsule":
            d, c, n = capsule_query(p, s[0], s[1])
        else:
            d, c, n = cylinder_query(p, s[0], s[1])
        if self._identity:
            return d, c + np.asarray(self.pos), n
        return d, c @ self._rot_t + np.asarray(self.pos), n @ self._rot_t

    def sdf(self, points: ArrayLike) -> F64:
        """Signed distance only (m, negative inside); cheaper than :meth:`query`."""
        p = self.to_local(points)
        s = self.size
        if self.kind == "box":
            return box_sdf(p, np.asarray(s))
        if self.kind == "sphere":
            return sphere_sdf(p, s[0])
        if self.kind == "capsule":
            return capsule_sdf(p, s[0], s[1])
        return cylinder_sdf(p, s[0], s[1])

    # --------------------------------------------------------------- sampling
    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[F64, F64]:
        """``n`` area-uniform surface points and outward normals, object frame."""
        s = self.size
        if self.kind == "box":
            p, nrm = box_surface(np.asarray(s), n, rng)
        elif self.kind == "sphere":
            p, nrm = sphere_surface(s[0], n, rng)
        elif self.kind == "capsule":
            p, nrm = capsule_surface(s[0], s[1], n, rng)
        else:
            p, nrm = cylinder_surface(s[0], s[1], n, rng)
        return p @ self._rot_t + np.asarray(self.pos), nrm @ self._rot_t

    # ------------------------------------------------------------------ meshes
    def to_trimesh(self, sections: int = 48) -> trimesh.Trimesh:
        """A watertight triangle mesh of the primitive in the object frame.

        Boxes are exact; curved primitives are tessellated with ``sections``
        segments around their axis (inscribed polygons; spheres and capsules use
        at most 128, above which trimesh's UV meshes stop being watertight).
        """
        s = self.size
        t = self.transform
        if self.kind == "box":
            return trimesh.creation.box(extents=2.0 * np.asarray(s), transform=t)
        uv = min(sections, 128)
        if self.kind == "sphere":
            m = trimesh.creation.uv_sphere(radius=s[0], count=[uv, uv])
        elif self.kind == "capsule":
            m = trimesh.creation.capsule(height=2.0 * s[1], radius=s[0], count=[uv, uv])
        else:
            m = trimesh.creation.cylinder(radius=s[0], height=2.0 * s[1], sections=sections)
        m.apply_transform(t)
        return m
