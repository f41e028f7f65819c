"""Signed distance, closest surface point and outward normal of an object.

All inputs and outputs are in the OBJECT frame, metres; the signed distance is
negative inside. Transform world points with the object pose first.

:class:`ObjectSDF` has three back ends, picked by ``method``:

- ``"analytic"`` (default for objects whose ``sdf_source`` is ``"primitives"``):
  exact closed forms for box, capsule, cylinder and sphere, min over the
  union. That is exact outside and on the surface. Inside, where the nearest
  face of the deepest primitive is buried in another primitive, the min is only
  a bound (``|sdf|`` too small); for objects with an exact mesh (boxes sharing
  one orientation: boxes, tables, chair, crate) those few points are corrected
  with an exact point-to-mesh query, for the others (floor lamp, clothes
  stand) the bound is returned (see :mod:`models.geometry.primitives`).
- ``"mesh"`` (default for ``sdf_source == "mesh"``): exact point-to-triangle
  distance on the object's watertight mesh via ``trimesh.proximity``, sign from
  angle-weighted pseudo-normals (:class:`MeshSDF`). Exact but much slower than
  the analytic path, and slower the more triangles and the farther the points.
- ``"grid"``: values and normals of the exact back end precomputed on a regular
  grid around the object and trilinearly interpolated; queries outside the grid
  fall back to the exact back end. The closest point is ``p - sdf · n``. Error
  is O(spacing) near edges and corners, O(spacing²) on smooth surfaces.

The normal is the outward surface normal at the closest point (the SDF
gradient away from the medial axis): ``(p - closest) / |sdf|`` outside,
``(closest - p) / |sdf|`` inside, the face normal on the surface.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Literal

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from models.geometry.union import covered, union_query, union_sdf

if TYPE_CHECKING:
    from models.objects.model import ObjectModel

__all__ = ["ObjectSDF", "MeshSDF", "SDFGrid", "Method", "mesh_query", "object_sdf"]

log = logging.getLogger(__name__)

Method = Literal["auto", "analytic", "mesh", "grid"]
F64 = NDArray[np.float64]
Result = tuple[F64, F64, F64]


def _points(points: ArrayLike) -> F64:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {np.shape(points)}")
    return p


class MeshSDF:
    """Exact signed distance to a watertight, outward-oriented triangle mesh.

    Distances and closest points come from ``trimesh.proximity.closest_point``.
    The sign uses angle-weighted pseudo-normals (Bærentzen & Aanæs, 2005) at
    the closest feature (face, edge or vertex), which is exact for closed,
    consistently oriented meshes and far cheaper than ray-casting
    (``mesh.contains``).
    """

    def __init__(self, mesh: trimesh.Trimesh) -> None:
        if not mesh.is_watertight:
            raise ValueError("MeshSDF needs a watertight mesh")
        self.mesh = mesh
        faces = np.asarray(mesh.faces)
        fn = np.asarray(mesh.face_normals, dtype=np.float64)
        self._fn = fn
        vn = np.zeros((len(mesh.vertices), 3))
        np.add.at(vn, faces, fn[:, None, :] * np.asarray(mesh.face_angles)[:, :, None])
        self._vn = vn
        # edge k of a face is opposite vertex k: (v1, v2), (v2, v0), (v0, v1)
        fe = np.sort(np.stack([faces[:, [1, 2]], faces[:, [2, 0]], faces[:, [0, 1]]], axis=1), axis=2)  # (F, 3, 2)
        uniq, inv = np.unique(fe.reshape(-1, 2), axis=0, return_inverse=True)
        en = np.zeros((len(uniq), 3))
        np.add.at(en, inv.reshape(-1), np.repeat(fn, 3, axis=0))
        self._face_edge = inv.reshape(-1, 3)
        self._en = en

    def _pseudo_normal(self, closest: F64, tri: NDArray[np.intp]) -> F64:
        faces = np.asarray(self.mesh.faces)
        tris = np.asarray(self.mesh.vertices)[faces[tri]]
        bary = trimesh.triangles.points_to_barycentric(tris, closest)
        small = bary < 1e-7
        nsmall = small.sum(axis=1)
        out = self._fn[tri].copy()
        edge = nsmall == 1
        if np.any(edge):
            k = np.argmax(small[edge], axis=1)
            out[edge] = self._en[self._face_edge[tri[edge], k]]
        vert = nsmall >= 2
        if np.any(vert):
            k = np.argmax(bary[vert], axis=1)
            out[vert] = self._vn[faces[tri[vert], k]]
        return out

    def query(self, points: ArrayLike) -> Result:
        """``(sdf (N,), closest (N, 3), normal (N, 3))``, negative inside."""
        p = _points(points)
        if p.shape[0] == 0:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        closest, dist, tri = trimesh.proximity.closest_point(self.mesh, p)
        pn = self._pseudo_normal(closest, tri)
        diff = p - closest
        sign = np.where(np.einsum("ij,ij->i", diff, pn) < 0.0, -1.0, 1.0)
        sdf = sign * dist
        on_surface = dist < 1e-9
        n = sign[:, None] * diff / np.where(on_surface, 1.0, dist)[:, None]
        pn_unit = pn / np.maximum(np.linalg.norm(pn, axis=1, keepdims=True), 1e-300)
        n[on_surface] = pn_unit[on_surface]
        return sdf, closest, n


def mesh_query(mesh: trimesh.Trimesh, points: ArrayLike) -> Result:
    """Exact SDF, closest point and outward normal on a watertight mesh (one-off :class:`MeshSDF`)."""
    return MeshSDF(mesh).query(points)


@dataclass(frozen=True)
class SDFGrid:
    """SDF values and unit normals on a regular grid (object frame).

    Attributes:
        origin: position of grid node (0, 0, 0) (m).
        spacing: node spacing (m).
        values: ``(nx, ny, nz)`` signed distances (float32, m).
        normals: ``(nx, ny, nz, 3)`` outward unit normals (float32).
    """

    origin: F64
    spacing: float
    values: NDArray[np.float32]
    normals: NDArray[np.float32]

    @classmethod
    def build(cls, exact: ObjectSDF, bounds: F64, spacing: float, padding: float) -> SDFGrid:
        lo = np.asarray(bounds[0]) - padding
        hi = np.asarray(bounds[1]) + padding
        shape = np.ceil((hi - lo) / spacing).astype(int) + 1
        axes = [lo[a] + spacing * np.arange(shape[a]) for a in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        vals = np.empty(pts.shape[0], dtype=np.float32)
        nrms = np.empty((pts.shape[0], 3), dtype=np.float32)
        chunk = 200_000
        for s in range(0, pts.shape[0], chunk):
            d, _, n = exact.query(pts[s : s + chunk])
            vals[s : s + chunk] = d
            nrms[s : s + chunk] = n
        log.info(
            "SDFGrid: %s nodes at %.1f mm (%.1f MB)", tuple(shape), 1e3 * spacing, (vals.nbytes + nrms.nbytes) / 1e6
        )
        return cls(lo, float(spacing), vals.reshape(tuple(shape)), nrms.reshape(tuple(shape) + (3,)))

    def interpolate(self, points: F64) -> tuple[NDArray[np.bool_], F64, F64]:
        """``(inside_grid (N,), sdf (N,), normal (N, 3))``; values are only
        meaningful where ``inside_grid``."""
        shape = np.array(self.values.shape)
        u = (points - self.origin) / self.spacing
        ok = np.all((u >= 0.0) & (u <= shape - 1), axis=1)
        i0 = np.clip(np.floor(u).astype(np.int64), 0, shape - 2)
        t = np.clip(u - i0, 0.0, 1.0)
        sdf = np.zeros(points.shape[0])
        nrm = np.zeros((points.shape[0], 3))
        for dx in (0, 1):
            wx = t[:, 0] if dx else 1.0 - t[:, 0]
            for dy in (0, 1):
                wy = t[:, 1] if dy else 1.0 - t[:, 1]
                for dz in (0, 1):
                    wz = t[:, 2] if dz else 1.0 - t[:, 2]
                    w = wx * wy * wz
                    ix, iy, iz = i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz
                    sdf += w * self.values[ix, iy, iz]
                    nrm += w[:, None] * self.normals[ix, iy, iz]
        norm = np.linalg.norm(nrm, axis=1, keepdims=True)
        ok &= norm[:, 0] > 1e-6  # normals cancel across the medial axis: use the exact back end
        nrm = nrm / np.maximum(norm, 1e-12)
        return ok, sdf, nrm


class ObjectSDF:
    """Batched signed-distance queries on one object (object frame, metres).

    Args:
        obj: the object.
        method: ``auto`` (analytic for primitive objects, mesh otherwise),
            ``analytic``, ``mesh`` or ``grid`` (module docstring).
        grid_spacing: grid node spacing (m) for ``grid``; default 1 cm.
        grid_padding: margin (m) around the object's bounds for ``grid``;
            default 5 cm.

    Example:
        >>> from models import objects
        >>> sdf = ObjectSDF(objects.get("smallbox"))
        >>> d, c, n = sdf.query([[0.0, 0.0, 0.5]])   # 0.28 m above the box top
        >>> round(float(d[0]), 3), n[0].tolist()
        (0.28, [0.0, 0.0, 1.0])
    """

    def __init__(
        self,
        obj: ObjectModel,
        method: Method = "auto",
        *,
        grid_spacing: float | None = None,
        grid_padding: float | None = None,
    ) -> None:
        self.obj = obj
        exact: Literal["analytic", "mesh"] = "analytic" if obj.sdf_source == "primitives" else "mesh"
        if method == "auto":
            method = exact
        if method == "analytic" and obj.sdf_source != "primitives":
            raise ValueError(f"{obj.name}: no analytic SDF (its SDF geometry is a mesh); use 'mesh' or 'grid'")
        if method not in ("analytic", "mesh", "grid"):
            raise ValueError(f"unknown SDF method {method!r}")
        self.method: Literal["analytic", "mesh", "grid"] = method  # type: ignore[assignment]
        self.exact_method = exact
        self._grid: SDFGrid | None = None
        self._mesh_sdf: MeshSDF | None = None
        if method == "grid":
            spacing = grid_spacing if grid_spacing is not None else 0.01
            padding = grid_padding if grid_padding is not None else 0.05
            self._grid = SDFGrid.build(self._exact_view(), obj.bounds, spacing, padding)

    def _exact_view(self) -> ObjectSDF:
        view = object.__new__(ObjectSDF)
        view.obj, view.method, view.exact_method, view._grid = self.obj, self.exact_method, self.exact_method, None
        view._mesh_sdf = None
        return view

    @property
    def grid(self) -> SDFGrid | None:
        """The precomputed grid (``method="grid"`` only)."""
        return self._grid

    def _exact(self, p: F64) -> Result:
        """The exact back end: the chosen method, or the grid's source for ``grid``."""
        base = self.exact_method if self.method == "grid" else self.method
        if base == "analytic":
            prims = self.obj.primitives
            d, c, n, idx = union_query(prims, p)
            if self.obj.mesh_is_exact and len(prims) > 1:
                # inside points whose nearest primitive face is buried in another
                # primitive: the exact union mesh gives the true nearest boundary point
                inside = np.flatnonzero(d < 0.0)
                if inside.size:
                    bad = inside[covered(prims, c[inside], idx[inside])]
                    if bad.size:
                        cm, dist, _ = trimesh.proximity.closest_point(self.obj.mesh, p[bad])
                        d[bad] = -dist
                        c[bad] = cm
                        n[bad] = (cm - p[bad]) / np.maximum(dist, 1e-300)[:, None]
            return d, c, n
        if self._mesh_sdf is None:
            self._mesh_sdf = MeshSDF(self.obj.mesh)
        return self._mesh_sdf.query(p)

    def query(self, points: ArrayLike) -> Result:
        """``(sdf (N,), closest (N, 3), normal (N, 3))`` for points ``(N, 3)``."""
        p = _points(points)
        if self.method != "grid":
            return self._exact(p)
        assert self._grid is not None
        ok, sdf, nrm = self._grid.interpolate(p)
        closest = p - sdf[:, None] * nrm
        if not np.all(ok):
            bad = ~ok
            d, c, n = self._exact(p[bad])
            sdf[bad], closest[bad], nrm[bad] = d, c, n
        return sdf, closest, nrm

    def sdf(self, points: ArrayLike) -> F64:
        """Signed distance only ``(N,)`` (cheaper on the analytic back end)."""
        p = _points(points)
        if self.method == "analytic":
            return union_sdf(self.obj.primitives, p)
        return self.query(p)[0]

    def __repr__(self) -> str:
        return f"ObjectSDF({self.obj.name!r}, method={self.method!r})"


@lru_cache(maxsize=64)
def object_sdf(obj: ObjectModel, method: Method = "auto") -> ObjectSDF:
    """A cached :class:`ObjectSDF` per (object, method) for this process."""
    return ObjectSDF(obj, method)
