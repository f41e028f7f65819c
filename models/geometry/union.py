"""Signed distance, closest points and surface samples of a union of primitives.

An object is the union of its :class:`~models.geometry.primitives.Primitive`
shapes, all placed in the OBJECT frame; points are ``(N, 3)`` in that frame,
distances in metres, negative inside.

For a union (:func:`union_query`) the minimum over primitives is
exact outside and on the surface. Inside a region where primitives overlap it
is a conservative bound: ``|sdf|`` is the depth in the deepest single
primitive, which can be smaller than the true depth in the union, and the
returned closest point then lies on that primitive's surface (possibly inside
another primitive). Points inside exactly one primitive whose nearest surface
point is not covered by another primitive are exact.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.geometry.primitives import Primitive

__all__ = ["union_query", "union_sdf", "union_sample_surface", "covered"]

F64 = NDArray[np.float64]


def union_query(
    primitives: tuple[Primitive, ...] | list[Primitive], points: ArrayLike
) -> tuple[F64, F64, F64, NDArray[np.intp]]:
    """SDF, closest point and normal of a union of primitives (min over them).

    Returns ``(sdf (N,), closest (N, 3), normal (N, 3), index (N,))`` where
    ``index`` names the primitive that attains the minimum. See the module
    docstring for exactness inside overlaps.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not primitives:
        raise ValueError("union_query needs at least one primitive")
    primitives = list(primitives)
    best_d = np.full(p.shape[0], np.inf)
    best_c = np.zeros_like(p)
    best_n = np.zeros_like(p)
    best_i = np.zeros(p.shape[0], dtype=np.intp)
    for i in _by_distance(primitives, p):
        prim = primitives[i]
        idx = _candidates(prim, p, best_d)
        if idx is None:
            d, c, n = prim.query(p)
            better = d < best_d
            best_d = np.where(better, d, best_d)
            best_c[better] = c[better]
            best_n[better] = n[better]
            best_i[better] = i
        elif idx.size:
            d, c, n = prim.query(p[idx])
            better = d < best_d[idx]
            j = idx[better]
            best_d[j] = d[better]
            best_c[j] = c[better]
            best_n[j] = n[better]
            best_i[j] = i
    return best_d, best_c, best_n, best_i


def covered(
    primitives: tuple[Primitive, ...] | list[Primitive], closest: ArrayLike, index: ArrayLike, tol: float = 1e-9
) -> NDArray[np.bool_]:
    """Whether each closest point (on primitive ``index``) lies strictly inside another primitive.

    For a point inside the union, :func:`union_query` is exact exactly when its
    closest point is not covered (then it lies on the union's boundary).
    """
    c = np.asarray(closest, dtype=np.float64).reshape(-1, 3)
    idx = np.asarray(index)
    out = np.zeros(c.shape[0], dtype=bool)
    if len(primitives) < 2 or c.shape[0] == 0:
        return out
    for j, prim in enumerate(primitives):
        sel = np.flatnonzero(idx != j)
        if sel.size:
            out[sel] |= prim.sdf(c[sel]) < -tol
    return out


def union_sdf(primitives: tuple[Primitive, ...] | list[Primitive], points: ArrayLike) -> F64:
    """Signed distance of a union of primitives (min over them), metres."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    d = np.full(p.shape[0], np.inf)
    for i in _by_distance(primitives, p):
        prim = primitives[i]
        idx = _candidates(prim, p, d)
        if idx is None:
            d = np.minimum(d, prim.sdf(p))
        elif idx.size:
            d[idx] = np.minimum(d[idx], prim.sdf(p[idx]))
    return d


def _by_distance(primitives: tuple[Primitive, ...] | list[Primitive], p: F64) -> list[int]:
    """Primitive indices ordered by distance from the batch's centroid (tight bounds early)."""
    order = list(range(len(primitives)))
    if len(primitives) < 3 or p.shape[0] == 0:
        return order
    c = p.mean(axis=0)
    return sorted(order, key=lambda i: float(np.linalg.norm(np.asarray(primitives[i].pos) - c)) - primitives[i].radius)


def _candidates(prim: Primitive, p: F64, best: F64) -> NDArray[np.intp] | None:
    """Indices of points whose bounding-sphere lower bound can beat ``best``.

    ``None`` means "all points" (the first primitive, or when culling would
    not pay off).
    """
    if not np.isfinite(best).any():
        return None
    diff = p - np.asarray(prim.pos)
    lower = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - prim.radius
    keep = lower < best
    if keep.mean() > 0.7:
        return None
    return np.flatnonzero(keep)


def union_sample_surface(
    primitives: tuple[Primitive, ...] | list[Primitive], n: int, rng: np.random.Generator, tol: float = 1e-9
) -> tuple[F64, F64]:
    """Area-uniform samples on the boundary of a union of primitives.

    Candidates are drawn on each primitive in proportion to its area and
    rejected when they lie inside (or on, within ``tol``) another primitive,
    so faces shared by touching primitives are correctly excluded. Points lie
    exactly on a primitive surface; normals are that primitive's outward normal.
    """
    prims = list(primitives)
    areas = np.array([p.area for p in prims])
    probs = areas / areas.sum()
    pts: list[F64] = []
    nrms: list[F64] = []
    have = 0
    accept = 1.0
    for _ in range(100):
        need = n - have
        m = math.ceil(need / max(accept, 0.05) * 1.2) + 16
        which = rng.choice(len(prims), size=m, p=probs)
        cand = np.empty((m, 3))
        cnrm = np.empty((m, 3))
        for i, prim in enumerate(prims):
            sel = which == i
            k = int(sel.sum())
            if k:
                cand[sel], cnrm[sel] = prim.sample_surface(k, rng)
        keep = np.ones(m, dtype=bool)
        if len(prims) > 1:
            for i, prim in enumerate(prims):
                other = which != i
                if np.any(other):
                    d = prim.sdf(cand[other])
                    idx = np.flatnonzero(other)
                    keep[idx[d < tol]] = False
        accept = max(float(keep.mean()), 1e-3)
        pts.append(cand[keep])
        nrms.append(cnrm[keep])
        have += int(keep.sum())
        if have >= n:
            break
    else:  # pragma: no cover - only for degenerate unions
        raise RuntimeError("surface sampling of the primitive union did not converge")
    return np.concatenate(pts)[:n], np.concatenate(nrms)[:n]
