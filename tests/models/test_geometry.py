"""Geometry features: signed distance, closest points, normals, BPS, sampling, meshing."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from models import objects
from models.geometry import MeshSDF, ObjectSDF, bps_basis, bps_descriptor, bps_points, sample_surface
from models.geometry.meshing import box_union_mesh, marching_tetrahedra
from models.geometry.primitives import Primitive
from models.geometry.union import covered, union_query
from spatial.transforms import quat_from_axis_angle

NINE = objects.names()
RNG_POSE = quat_from_axis_angle([0.4, -0.7, 0.3])


def _near_surface(obj, n: int, seed: int, lo: float = -0.02, hi: float = 0.05) -> np.ndarray:
    pts, nrm = sample_surface(obj, n, seed)
    off = np.random.default_rng(seed + 1).uniform(lo, hi, size=(n, 1))
    return pts + off * nrm


def _box_points(obj, n: int, seed: int, pad: float = 0.05) -> np.ndarray:
    lo, hi = obj.bounds
    return np.random.default_rng(seed).uniform(lo - pad, hi + pad, size=(n, 3))


# ------------------------------------------------------------ primitives vs trimesh
@pytest.mark.parametrize(
    ("kind", "size", "tol"),
    [
        ("box", (0.1, 0.2, 0.15), 1e-9),
        # curved primitives against 128-sided tessellations (sagitta r·(1 - cos(π/128)) ≈ 3e-4·r)
        ("sphere", (0.12,), 1e-4),
        ("capsule", (0.06, 0.15), 1e-4),
        ("cylinder", (0.08, 0.12), 1e-4),
    ],
)
def test_primitive_sdf_matches_trimesh(kind, size, tol):
    prim = Primitive(kind, size, (0.05, -0.1, 0.2), tuple(RNG_POSE))
    mesh = prim.to_trimesh(sections=128)
    rng = np.random.default_rng(0)
    sp, sn = prim.sample_surface(200, rng)
    pts = sp + sn * rng.uniform(-0.4 * prim.min_feature, 0.1, size=(200, 1))
    d, c, n = prim.query(pts)
    dm, cm, nm = MeshSDF(mesh).query(pts)
    np.testing.assert_allclose(d, dm, atol=tol)
    assert 0.2 < np.mean(d < 0) < 0.8  # inside and outside points
    # closest points: on the surface, at distance |sdf|, where they are unique
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), np.abs(d), atol=1e-12)
    np.testing.assert_allclose(prim.sdf(c), 0.0, atol=1e-12)
    outside = d > 0.01
    np.testing.assert_allclose(c[outside], cm[outside], atol=10 * tol + 1e-9)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n[outside], nm[outside]), 1.0, atol=1e-2)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("kind", ["box", "sphere", "capsule", "cylinder"])
def test_primitive_normal_is_sdf_gradient(kind):
    size = {"box": (0.1, 0.2, 0.15), "sphere": (0.12,), "capsule": (0.06, 0.15), "cylinder": (0.08, 0.12)}[kind]
    prim = Primitive(kind, size, (0.0, 0.1, 0.0), tuple(RNG_POSE))
    pts = np.random.default_rng(1).uniform(-0.35, 0.35, size=(300, 3))
    _d, _, n = prim.query(pts)
    eps = 1e-6
    grad = np.stack([(prim.sdf(pts + eps * e) - prim.sdf(pts - eps * e)) / (2 * eps) for e in np.eye(3)], axis=1)
    ok = np.linalg.norm(grad, axis=1) > 0.999  # skip the medial axis (kinks of the SDF)
    assert ok.mean() > 0.9
    np.testing.assert_allclose(n[ok], grad[ok], atol=1e-4)


# ------------------------------------------------------------ objects
@pytest.mark.parametrize("name", NINE)
def test_object_sdf_against_the_watertight_mesh(name):
    obj = objects.get(name)
    sdf = ObjectSDF(obj)
    assert sdf.method == "analytic"
    exact = obj.mesh_is_exact
    # exact meshes: points anywhere around; approximated meshes: near-surface points (fast in trimesh)
    pts = _box_points(obj, 300, 0) if exact else _near_surface(obj, 150, 0)
    d, c, n = sdf.query(pts)
    dm, cm, nm = MeshSDF(obj.mesh).query(pts)
    if exact:
        tol = 1e-9
    elif obj.mesh_kind == "tessellation":
        tol = 2e-4
    else:  # marching tetrahedra: sharp edges are cut at the grid spacing
        tol = obj.mesh_spacing or 0.01
    np.testing.assert_allclose(d, dm, atol=tol)
    clear = np.abs(dm) > tol
    assert np.all(np.sign(d[clear]) == np.sign(dm[clear]))
    if exact:
        unique = np.abs(d) > 1e-3
        far_from_medial = np.einsum("ij,ij->i", n, nm) > 0.5
        sel = unique & far_from_medial
        np.testing.assert_allclose(c[sel], cm[sel], atol=1e-9)
    # self-consistency of the three outputs
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(pts - c, axis=1), np.abs(d), atol=1e-9)
    moved = np.abs(d) > 1e-6
    np.testing.assert_allclose(c[moved] + d[moved, None] * n[moved], pts[moved], atol=1e-9)


@pytest.mark.parametrize("name", NINE)
def test_sign_inside_and_outside(name):
    obj = objects.get(name)
    sdf = ObjectSDF(obj)
    centres = np.array([p.pos for p in obj.primitives])
    assert np.all(sdf.sdf(centres) < 0)
    lo, hi = obj.bounds
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    far = corners + 0.01 * np.sign(corners - obj.bounding_center)
    assert np.all(sdf.sdf(far) > 0)
    assert np.all(sdf.sdf(obj.bounding_center + [0.0, 0.0, 3 * obj.bounding_radius]) > 0)


def test_union_inside_is_a_bound_where_faces_are_buried():
    """Min over primitives: |sdf| <= true depth inside, equal when the nearest face is exposed."""
    obj = objects.get("floorlamp")
    pts = _near_surface(obj, 400, 3, lo=-0.03, hi=-0.001)
    d, c, _, idx = union_query(obj.primitives, pts)
    pts, d, c, idx = pts[d < 0], d[d < 0], c[d < 0], idx[d < 0]  # thin parts: some points exit again
    buried = covered(obj.primitives, c, idx)
    dm, _, _ = MeshSDF(obj.mesh).query(pts)
    tol = obj.mesh_spacing or 0.01
    exposed = ~buried & (dm < -tol)
    assert exposed.sum() > 50 and buried.sum() > 0
    np.testing.assert_allclose(d[exposed], dm[exposed], atol=tol)
    # where the nearest face is buried, the min is a bound: never deeper than the truth
    assert np.all(d[buried] >= dm[buried] - tol)


def test_mesh_sdf_sign_agrees_with_ray_tests():
    obj = objects.get("woodchair")
    pts = _box_points(obj, 300, 5)
    d, _, _ = MeshSDF(obj.mesh).query(pts)
    inside = obj.mesh.contains(pts)
    assert np.all((d < 0) == inside)


def test_mesh_method_for_user_mesh(tmp_path):
    mesh = trimesh.creation.annulus(r_min=0.05, r_max=0.12, height=0.1, sections=48)  # non-convex, watertight
    path = tmp_path / "ring.stl"
    mesh.export(path)
    obj = objects.from_mesh(path, "ring", 0.3)
    sdf = ObjectSDF(obj)
    assert sdf.method == "mesh"
    with pytest.raises(ValueError, match="no analytic SDF"):
        ObjectSDF(obj, "analytic")
    d, _c, _n = sdf.query([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.085, 0.0, 0.0]])
    assert d[0] > 0.04  # the hole is outside
    assert d[1] == pytest.approx(0.3 - 0.12, abs=1e-3)
    assert d[2] < -0.03


@pytest.mark.parametrize("name", ["largebox", "woodchair", "floorlamp"])
def test_grid_matches_exact_near_the_surface(name):
    obj = objects.get(name)
    exact = ObjectSDF(obj)
    grid = ObjectSDF(obj, "grid", grid_spacing=0.01)
    pts = _near_surface(obj, 400, 7)
    d0, _, n0 = exact.query(pts)
    d1, _c1, n1 = grid.query(pts)
    err = np.abs(d1 - d0)
    assert np.median(err) < 1e-3 and err.max() < 0.01  # O(h) only at edges and corners
    assert np.mean(np.einsum("ij,ij->i", n0, n1) > 0.95) > 0.8  # normals blend within a cell of an edge
    # outside the grid the exact back end answers
    far = obj.bounding_center + np.array([[0.0, 0.0, 2.0], [3.0, 0.0, 0.0]])
    np.testing.assert_allclose(grid.query(far)[0], exact.query(far)[0], atol=1e-12)


# ------------------------------------------------------------ BPS
def test_bps_basis_is_seeded_and_in_the_unit_ball():
    a, b, c = bps_basis(256, 0), bps_basis(256, 0), bps_basis(256, 1)
    assert a.shape == (256, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    r = np.linalg.norm(a, axis=1)
    assert r.max() <= 1.0 and 0.6 < np.median(r) < 0.9  # uniform in the ball: median r = 0.5^(1/3) ≈ 0.79


@pytest.mark.parametrize("name", NINE)
def test_bps_descriptor(name):
    obj = objects.get(name)
    x = bps_descriptor(obj)
    assert x.shape == (256,) and x.dtype == np.float32
    np.testing.assert_array_equal(x, bps_descriptor(obj, seed=0))
    assert not np.array_equal(x, bps_descriptor(obj, seed=1))
    pts = bps_points(obj)
    ref = ObjectSDF(obj).sdf(pts) / obj.bounding_radius
    np.testing.assert_allclose(x, ref.astype(np.float32), rtol=0, atol=1e-7)
    assert np.all(np.linalg.norm(pts - obj.bounding_center, axis=1) <= obj.bounding_radius + 1e-12)
    # the bounding sphere encloses the geometry
    assert np.linalg.norm(obj.mesh.vertices - obj.bounding_center, axis=1).max() <= obj.bounding_radius + 1e-9
    assert x.min() < 0 or name in ("clothesstand", "floorlamp", "woodchair", "largetable", "smalltable")
    assert x.max() <= 2.0


# ------------------------------------------------------------ sampling
@pytest.mark.parametrize("name", NINE)
def test_samples_lie_on_the_surface_with_matching_normals(name):
    obj = objects.get(name)
    pts, nrm = sample_surface(obj, 2000, seed=0)
    assert pts.shape == (2000, 3) and nrm.shape == (2000, 3)
    d, _, n = ObjectSDF(obj).query(pts)
    assert np.abs(d).max() < 1e-9
    assert np.einsum("ij,ij->i", nrm, n).min() > 0.999
    # outward: stepping along the normal leaves the object
    assert np.all(ObjectSDF(obj).sdf(pts + 1e-3 * nrm) > 0)
    p2, _ = sample_surface(obj, 2000, seed=0)
    np.testing.assert_array_equal(pts, p2)


def test_sampling_is_area_uniform_on_a_box():
    obj = objects.get("smallbox")
    _pts, nrm = sample_surface(obj, 60_000, seed=3)
    hx, hy, hz = obj.primitives[0].size
    area = np.array([hy * hz, hx * hz, hx * hy])
    frac = np.array([np.mean(np.abs(nrm[:, k]) > 0.5) for k in range(3)])
    np.testing.assert_allclose(frac, area / area.sum(), atol=0.01)


def test_sampling_union_area_matches_mesh_area():
    """Rejection keeps only the union's boundary: accepted fraction ≈ mesh area / sum of areas."""
    obj = objects.get("woodchair")
    total = sum(p.area for p in obj.primitives)
    rng = np.random.default_rng(0)
    from models.geometry.union import union_sample_surface

    n = 40_000
    cand_counts = rng.multinomial(n, [p.area / total for p in obj.primitives])
    kept = 0
    for i, (prim, k) in enumerate(zip(obj.primitives, cand_counts, strict=False)):
        p, _ = prim.sample_surface(int(k), rng)
        others = [q for j, q in enumerate(obj.primitives) if j != i]
        d = np.min([q.sdf(p) for q in others], axis=0)
        kept += int(np.sum(d >= 1e-9))
    assert kept / n == pytest.approx(obj.mesh.area / total, abs=0.01)
    pts, _ = union_sample_surface(obj.primitives, 1000, np.random.default_rng(1))
    assert MeshSDF(obj.mesh).query(pts)[0].__abs__().max() < 1e-9


def test_sampling_on_mesh_objects(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    path = tmp_path / "ball.obj"
    mesh.export(path)
    obj = objects.from_mesh(path, "ball", 0.2, collision="sphere")
    pts, nrm = sample_surface(obj, 500, seed=0)
    d, _, n = ObjectSDF(obj).query(pts)
    assert np.abs(d).max() < 1e-9
    assert np.einsum("ij,ij->i", nrm, n).min() > 0.99


# ------------------------------------------------------------ meshing
def test_marching_tetrahedra_sphere():
    r = 0.1
    m = marching_tetrahedra(lambda p: np.linalg.norm(p, axis=1) - r, np.array([[-r] * 3, [r] * 3]), 0.01)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert m.volume == pytest.approx(4 / 3 * np.pi * r**3, rel=0.02)
    np.testing.assert_allclose(np.linalg.norm(m.vertices, axis=1), r, atol=1e-6)


def test_box_union_mesh_is_exact_or_refuses():
    m = box_union_mesh(np.array([[0, 0, 0], [0.5, 0.5, 0.5]]), np.array([[1, 1, 1], [1.5, 1.5, 1.5]]))
    assert m is not None and m.is_watertight
    assert m.volume == pytest.approx(2.0 - 0.125)
    # boxes touching along an edge only: not an edge-manifold surface
    assert box_union_mesh(np.array([[0, 0, 0], [1, 1, 0]]), np.array([[1, 1, 1], [2, 2, 1]])) is None
