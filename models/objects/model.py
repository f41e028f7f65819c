"""ObjectModel: one manipulable object, ready for MuJoCo and geometry queries.

Frames and units
----------------
Everything is in the OBJECT frame, metres and kilograms:

- library objects built from primitives use ``frame="base_center"``: the
  origin is the centre of the object's footprint on the floor, z up; the object
  stands upright at the identity orientation with ``rest_height == 0``.
- mesh objects (the OMOMO largebox, user meshes) use ``frame="mesh"``: the
  mesh file's own frame, because OMOMO clips give object poses of that frame.
  Their fitted primitive then has a non-identity ``quat`` and an offset
  ``pos``, and they may need a rotation (``rest_quat``) to stand flat.

Geometry
--------
``primitives`` are the collision shapes (MuJoCo half-size convention).
``mesh`` is a WATERTIGHT trimesh of the geometry used for signed-distance
queries (``sdf_source``). For ``"primitives"`` it is built from them on first
access and cached: exact for a single box or a union of boxes sharing one
orientation, a 64-sided tessellation for a single curved primitive, and
marching tetrahedra over the union's SDF otherwise (vertices on the surface,
sharp edges cut at the grid spacing ``mesh_spacing``). For ``"mesh"`` it is
the watertight user mesh or its convex hull (see ``notes``). Do not mutate it.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
import trimesh

from models.geometry.meshing import box_union_mesh, marching_tetrahedra
from models.geometry.primitives import Primitive
from models.geometry.union import union_sdf
from models.objects.inertia import Inertia
from spatial.transforms import quat_to_mat

__all__ = ["ObjectModel", "GEOM_TYPE", "default_mesh_spacing"]

log = logging.getLogger(__name__)

GEOM_TYPE: dict[str, mujoco.mjtGeom] = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}

#: MuJoCo's default torsional and rolling friction, used with the spec's sliding coefficient.
TORSIONAL_FRICTION = 0.005
ROLLING_FRICTION = 0.0001


def default_mesh_spacing(prims: tuple[Primitive, ...] | list[Primitive]) -> float:
    """Grid spacing (m) for meshing a union: a third of the smallest feature, in [4, 10] mm."""
    return float(np.clip(min(p.min_feature for p in prims) / 3.0, 0.004, 0.010))


def _farthest(prim: Primitive, c: np.ndarray) -> float:
    """Largest distance from point ``c`` to any point of ``prim`` (object frame)."""
    pos = np.asarray(prim.pos)
    s = prim.size
    if prim.kind == "sphere":
        return float(np.linalg.norm(pos - c) + s[0])
    r = prim.rotation
    if prim.kind == "box":
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
        corners = pos + (signs * np.asarray(s)) @ r.T
        return float(np.linalg.norm(corners - c, axis=1).max())
    u = r[:, 2]
    ends = [pos + s[1] * u, pos - s[1] * u]
    if prim.kind == "capsule":
        return max(float(np.linalg.norm(e - c)) + s[0] for e in ends)
    out = 0.0
    for e in ends:
        v = e - c
        a = float(np.dot(v, u))
        perp = float(np.linalg.norm(v - a * u))
        out = max(out, math.hypot(a, perp + s[0]))
    return out


def _rot4(r: np.ndarray) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = r
    return t


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A rigid object: collision primitives, mass properties and a watertight query mesh.

    Attributes:
        name: library name (or the user's name for ``from_mesh`` objects).
        mass: total mass (kg).
        friction: sliding friction coefficient of the collision geoms.
        primitives: collision primitives in the object frame.
        inertia: COM and principal inertia in the object frame.
        frame: ``"base_center"`` or ``"mesh"`` (module docstring).
        sdf_source: geometry behind signed distance: ``"primitives"`` (analytic)
            or ``"mesh"`` (the watertight ``query_mesh``).
        visual_mesh_path: the real mesh file for the visual geom, or ``None``
            (then the visual is one geom per primitive).
        visual_mesh_scale: uniform scale of that file to metres.
        rest_quat: orientation (w, x, y, z) in which the object stands flat on
            the floor (identity for objects built from primitives).
        rgba: visual colour.
        collision_meshes: extra convex collision meshes (object frame), used
            by user meshes fitted with ``collision="hull"``.
        query_mesh: the watertight mesh for ``sdf_source="mesh"`` objects.
        mesh_spacing: marching-tetrahedra grid spacing (m) for multi-primitive
            objects (used only when they are not boxes sharing one orientation).
        source: provenance of the numbers (from the spec's ``source:``).
        notes: approximations made while building (human-readable).
        spec_path: the YAML file, for library objects.
    """

    name: str
    mass: float
    friction: float
    primitives: tuple[Primitive, ...]
    inertia: Inertia
    frame: Literal["base_center", "mesh"] = "base_center"
    sdf_source: Literal["primitives", "mesh"] = "primitives"
    visual_mesh_path: Path | None = None
    visual_mesh_scale: float = 1.0
    rest_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.72, 0.6, 0.45, 1.0)
    collision_meshes: tuple[trimesh.Trimesh, ...] = ()
    query_mesh: trimesh.Trimesh | None = None
    mesh_spacing: float | None = None
    source: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    spec_path: Path | None = None

    def __post_init__(self) -> None:
        if not self.primitives and not self.collision_meshes:
            raise ValueError(f"object {self.name!r} has no collision geometry")
        if self.sdf_source == "primitives" and not self.primitives:
            raise ValueError(f"object {self.name!r}: sdf_source='primitives' needs primitives")
        if self.sdf_source == "mesh":
            if self.query_mesh is None or not self.query_mesh.is_watertight:
                raise ValueError(f"object {self.name!r}: sdf_source='mesh' needs a watertight query_mesh")

    # ------------------------------------------------------------ geometry
    @cached_property
    def _built_mesh(self) -> tuple[trimesh.Trimesh, str]:
        """(watertight mesh, how it was made): built once per object."""
        if self.sdf_source == "mesh":
            assert self.query_mesh is not None
            return self.query_mesh, "query_mesh"
        prims = self.primitives
        if len(prims) == 1:
            kind = "box" if prims[0].kind == "box" else "tessellation"
            m = prims[0].to_trimesh(sections=64)
        else:
            m, kind = None, "marching_tetrahedra"
            if all(p.kind == "box" and p.quat == prims[0].quat for p in prims):
                r = prims[0].rotation
                centres = np.array([p.pos for p in prims]) @ r  # in the common box frame
                half = np.array([p.size for p in prims])
                m = box_union_mesh(centres - half, centres + half)
                if m is not None:
                    m.apply_transform(_rot4(r))
                    kind = "box_union"
                    log.info("%s: exact union of %d boxes: %d faces", self.name, len(prims), len(m.faces))
            if m is None:
                spacing = self.mesh_spacing or default_mesh_spacing(prims)
                m = marching_tetrahedra(lambda p: union_sdf(prims, p), self._primitive_bounds(), spacing)
                log.info(
                    "%s: meshed %d primitives at %.1f mm: %d faces", self.name, len(prims), 1e3 * spacing, len(m.faces)
                )
        if not m.is_watertight:  # pragma: no cover - guarded by tests
            raise RuntimeError(f"{self.name}: query mesh is not watertight")
        return m, kind

    @property
    def mesh(self) -> trimesh.Trimesh:
        """Watertight trimesh (object frame, m) of the signed-distance geometry (built on first use)."""
        return self._built_mesh[0]

    @property
    def mesh_kind(self) -> str:
        """How ``mesh`` was made: ``box``, ``box_union`` (both exact), ``tessellation``
        (64 sides), ``marching_tetrahedra`` (edges cut at ``mesh_spacing``) or ``query_mesh``."""
        return self._built_mesh[1]

    @property
    def mesh_is_exact(self) -> bool:
        """True when ``mesh`` is exactly the SDF geometry (not a tessellation)."""
        return self.mesh_kind in ("box", "box_union", "query_mesh")

    def _primitive_bounds(self) -> np.ndarray:
        boxes = np.array([p.aabb() for p in self.primitives])
        return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])

    @cached_property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds ``(2, 3)`` of the SDF geometry in the object frame (m)."""
        if self.sdf_source == "primitives":
            return self._primitive_bounds()
        assert self.query_mesh is not None
        return np.asarray(self.query_mesh.bounds, dtype=np.float64)

    @cached_property
    def bounding_center(self) -> np.ndarray:
        """Centre (object frame, m) of the bounding sphere: the centre of ``bounds``."""
        return self.bounds.mean(axis=0)

    @cached_property
    def bounding_radius(self) -> float:
        """Radius (m) of the sphere about ``bounding_center`` enclosing the SDF geometry."""
        c = self.bounding_center
        if self.sdf_source == "primitives":
            return max(_farthest(p, c) for p in self.primitives)
        assert self.query_mesh is not None
        return float(np.linalg.norm(self.query_mesh.vertices - c, axis=1).max())

    @property
    def volume(self) -> float:
        """Volume (m³) of the watertight query mesh."""
        return float(self.mesh.volume)

    # ---------------------------------------------------------- resting pose
    def lowest_z(self, quat: tuple[float, float, float, float] | np.ndarray = (1.0, 0.0, 0.0, 0.0)) -> float:
        """Lowest world z of the collision geometry with the object frame at the origin, rotated by ``quat``."""
        zs = [p.lowest_z(quat) for p in self.primitives]
        if self.collision_meshes:
            r = quat_to_mat(np.asarray(quat, dtype=np.float64))
            zs += [float((m.vertices @ r.T)[:, 2].min()) for m in self.collision_meshes]
        return min(zs)

    @property
    def rest_height(self) -> float:
        """Height (m) of the object-frame origin above the floor (z = 0) when the
        object, at the IDENTITY orientation, touches the floor with its lowest
        collision point: ``-lowest_z(identity)``.

        It is 0 for library objects (base-centre frame, upright at identity).
        For mesh-frame objects whose mesh is tilted in its frame (the OMOMO
        largebox) identity is not a flat rest: use :meth:`rest_pose` for that.
        """
        return -self.lowest_z()

    def rest_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose ``(pos (3,), quat (4,) wxyz)`` standing flat on the floor at x = y = 0."""
        q = np.asarray(self.rest_quat, dtype=np.float64)
        return np.array([0.0, 0.0, -self.lowest_z(q)]), q

    # -------------------------------------------------------------- MuJoCo
    def add_to(
        self,
        parent: mujoco.MjsBody,
        *,
        name: str = "object",
        free: bool = True,
        pos: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0),
        quat: tuple[float, float, float, float] | np.ndarray = (1.0, 0.0, 0.0, 0.0),
    ) -> mujoco.MjsBody:
        """Add the object as a child body of ``parent`` and return that body.

        The body is named ``name`` and placed at ``pos``/``quat`` (parent frame;
        for a free body this is the initial pose, ``qpos`` overrides it). It gets:

        - a free joint ``f"{name}_free"`` if ``free`` (MuJoCo allows free joints
          only on children of the world body);
        - collision geoms ``f"{name}_col{i}"``, one per primitive (then one per
          convex collision mesh), group 3, friction ``(friction, 0.005, 0.0001)``;
          other contact parameters are left at their defaults for the scene to set;
        - visual geoms in group 2 with ``contype = conaffinity = 0``: the real
          mesh ``f"{name}_visual"`` when ``visual_mesh_path`` is set, otherwise
          ``f"{name}_visual{i}"`` per primitive (exact shapes);
        - an explicit inertial (``mass``, ``inertia``), so no geom contributes mass.

        Assets (meshes) are named ``f"{name}_..."`` and added to ``parent``'s spec.
        """
        child = mujoco.MjSpec()
        body = child.worldbody.add_body(name="body", pos=list(map(float, pos)), quat=list(map(float, quat)))
        if free:
            body.add_freejoint(name="free")
        self._add_collision_geoms(child, body)
        self._add_visual_geoms(child, body)
        body.explicitinertial = True
        body.mass = float(self.mass)
        body.ipos = list(self.inertia.com)
        body.iquat = list(self.inertia.quat)
        body.inertia = list(self.inertia.diag)
        attached = parent.add_frame().attach_body(body, f"{name}_", "")
        attached.name = name
        return attached

    def _add_collision_geoms(self, spec: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        """Collision geoms ``col{i}``: one per primitive, then one per convex mesh (group 3)."""
        fric = [float(self.friction), TORSIONAL_FRICTION, ROLLING_FRICTION]
        col_rgba = [0.8, 0.3, 0.3, 0.4]
        for i, prim in enumerate(self.primitives):
            _add_primitive_geom(body, f"col{i}", prim, friction=fric, group=3, rgba=col_rgba)
        for j, hull in enumerate(self.collision_meshes):
            mesh = spec.add_mesh(name=f"hull{j}")
            mesh.uservert = np.asarray(hull.vertices, dtype=np.float32).ravel().tolist()
            mesh.userface = np.asarray(hull.faces, dtype=np.int32).ravel().tolist()
            body.add_geom(
                name=f"col{len(self.primitives) + j}",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=f"hull{j}",
                friction=fric,
                group=3,
                rgba=col_rgba,
            )

    def _add_visual_geoms(self, spec: mujoco.MjSpec, body: mujoco.MjsBody) -> None:
        """Visual geoms (group 2, no contact): the real mesh ``visual`` if set, else ``visual{i}`` per primitive."""
        rgba = list(self.rgba)
        if self.visual_mesh_path is not None:
            mesh = spec.add_mesh(name="visual")
            mesh.file = str(self.visual_mesh_path)
            mesh.scale = [self.visual_mesh_scale] * 3
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # open scans have no volume
            body.add_geom(
                name="visual",
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname="visual",
                group=2,
                contype=0,
                conaffinity=0,
                rgba=rgba,
            )
            return
        for i, prim in enumerate(self.primitives):
            _add_primitive_geom(body, f"visual{i}", prim, group=2, contype=0, conaffinity=0, rgba=rgba)


def _add_primitive_geom(body: mujoco.MjsBody, name: str, prim: Primitive, **attrs: Any) -> None:
    """One geom for ``prim`` (its kind, MuJoCo half sizes padded to 3, pose in the object frame) with ``attrs``."""
    body.add_geom(name=name, type=GEOM_TYPE[prim.kind], size=list(prim.size) + [0.0] * (3 - len(prim.size)),
                  pos=list(prim.pos), quat=list(prim.quat), **attrs)
