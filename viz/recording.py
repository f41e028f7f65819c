"""A :class:`~viz.trajectory.Trajectory` as a Rerun recording (``.rrd``): what a video shows, explorable.

Entities (world frame z-up, metres; timelines ``frame`` (index at the clip's
fps) and ``time`` (seconds)):

* ``world/robot/<body>/<geom>`` and ``world/object/<body>/<geom>``: every geom the video
  shows (MuJoCo groups 0-2 of ``models.scene.build(object=..., table=False)``,
  the floor left out) as a static ``Mesh3D`` in its own geom frame, posed per
  frame by a ``Transform3D`` from forward kinematics of ``robot_qpos`` and
  ``object_pose``;
* ``world/ghost/<body>/<geom>``: the same geoms, translucent, posed by the
  reference (``ghost_qpos`` / ``ghost_object_pose``; frame ``i`` shows the
  ghost's frame ``min(i, G - 1)``, as the video does);
* ``world/contact_forces``: one arrow per hand link from its position,
  ``FORCE_SCALE_M_PER_N`` m per N of the measured contact force, and
  ``world/contact_points``: the positions of the hand links that touch (nonzero
  force), both on the frames where any force is nonzero;
* ``scalars/contact_force_n/<side>``: the summed force magnitude on each
  hand's links (N); ``scalars/pelvis_error_m``: the pelvis's distance from the
  ghost's (m), when there is a ghost; ``scalars/contact_label/<link>``: the
  reference's per-link contact label in {-1, 0, 1}, when the trajectory carries
  them (references, plans, episodes); ``scalars/<name>`` for each of the
  trajectory's ``series`` (an episode's ``reward/<term>`` and ``reward/total``,
  the weighted reward terms of each step; NaN frames are left out).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import trimesh
from numpy.typing import NDArray

from models import scene as scene_mod
from models.robot import names
from viz.trajectory import FORCE_SCALE_M_PER_N, GHOST_RGBA, Trajectory

__all__ = ["RecordingStats", "write_recording"]

_SHOWN_GROUPS = (0, 1, 2)


@dataclass(frozen=True)
class RecordingStats:
    """What :func:`write_recording` wrote: frames, geoms per pose set, whether ghost and forces are in it."""

    path: Path
    frames: int
    robot_geoms: int
    object_geoms: int
    ghost: bool
    forces: bool


def _geom_mesh(m: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """Geom ``g`` as a triangle mesh in its own frame (None for planes and types without a surface)."""
    t, s = int(m.geom_type[g]), m.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        k = int(m.geom_dataid[g])
        v0, nv = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
        f0, nf = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
        return trimesh.Trimesh(m.mesh_vert[v0:v0 + nv].copy(), m.mesh_face[f0:f0 + nf].copy(), process=False)
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2.0 * s[:3])
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=float(s[0]))
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2.0 * float(s[1]), radius=float(s[0]), count=[16, 16])
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=float(s[0]), height=2.0 * float(s[1]), sections=24)
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        sphere.apply_scale(s[:3])
        return sphere
    return None


def _rgba(m: mujoco.MjModel, g: int) -> NDArray[np.uint8]:
    mat = int(m.geom_matid[g])
    rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
    return (np.clip(rgba, 0.0, 1.0) * 255).round().astype(np.uint8)


def _geom_path(m: mujoco.MjModel, g: int) -> str:
    """``<body>/<geom>`` (unnamed geoms: ``geom<id>``)."""
    return f"{m.body(int(m.geom_bodyid[g])).name}/{m.geom(g).name or f'geom{g}'}"


def _poses(m: mujoco.MjModel, qpos: NDArray[np.float64], obj: NDArray[np.float64] | None,
           obj_adr: int | None, geoms: list[int]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World positions ``(F, n, 3)`` and rotation matrices ``(F, n, 3, 3)`` of ``geoms`` at each frame."""
    d = mujoco.MjData(m)
    pos = np.empty((len(qpos), len(geoms), 3))
    mat = np.empty((len(qpos), len(geoms), 3, 3))
    for i, q in enumerate(qpos):
        d.qpos[: names.NQ_ROBOT] = q
        if obj is not None and obj_adr is not None:
            d.qpos[obj_adr: obj_adr + 7] = obj[i]
        mujoco.mj_kinematics(m, d)
        pos[i] = d.geom_xpos[geoms]
        mat[i] = d.geom_xmat[geoms].reshape(-1, 3, 3)
    return pos, mat


def write_recording(traj: Trajectory, out: str | Path, *, ghost: bool = True, forces: bool = True,
                    application_id: str = "weave") -> RecordingStats:
    """Write ``traj`` to the Rerun recording ``out`` (``.rrd``); see the module docstring for its entities."""
    import rerun as rr

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sc = scene_mod.build(object=traj.object_name, table=False)
    m = sc.model
    obj_body = m.body(scene_mod.OBJECT_BODY).id if traj.object_name is not None else -1
    shown = [g for g in range(m.ngeom) if int(m.geom_group[g]) in _SHOWN_GROUPS
             and int(m.geom_type[g]) != mujoco.mjtGeom.mjGEOM_PLANE and int(m.geom_bodyid[g]) != 0]
    meshes = {g: _geom_mesh(m, g) for g in shown}
    shown = [g for g in shown if meshes[g] is not None]
    is_object = {g: obj_body >= 0 and int(m.body_rootid[m.geom_bodyid[g]]) == obj_body for g in shown}
    obj_adr = sc.object_qpos_adr if traj.object_name is not None else None
    f = traj.frames
    frame_col = rr.TimeColumn("frame", sequence=np.arange(f))
    time_col = rr.TimeColumn("time", duration=np.arange(f) / traj.fps)

    rec = rr.RecordingStream(application_id=application_id)
    rec.save(str(out))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def log_set(prefix: str, qpos: NDArray[np.float64], obj: NDArray[np.float64] | None,
                tint: tuple[float, float, float, float] | None) -> None:
        pos, mat = _poses(m, qpos, obj, obj_adr, shown)
        for j, g in enumerate(shown):
            mesh = meshes[g]
            assert mesh is not None
            kind = "object" if is_object[g] else "robot"
            path = f"world/{prefix or kind}/{_geom_path(m, g)}"
            color = _rgba(m, g) if tint is None else (np.array(tint) * 255).round().astype(np.uint8)
            rec.log(path, rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces,
                                    vertex_normals=mesh.vertex_normals, albedo_factor=color), static=True)
            rec.send_columns(path, indexes=[frame_col, time_col],
                             columns=rr.Transform3D.columns(translation=pos[:, j], mat3x3=mat[:, j]))

    log_set("", traj.robot_qpos, traj.object_pose, None)
    has_ghost = ghost and traj.ghost_qpos is not None
    if has_ghost:
        assert traj.ghost_qpos is not None
        g_idx = np.minimum(np.arange(f), len(traj.ghost_qpos) - 1)
        g_obj = traj.ghost_object_pose[g_idx] if traj.ghost_object_pose is not None else None
        log_set("ghost", traj.ghost_qpos[g_idx], g_obj, GHOST_RGBA)
        err = np.linalg.norm(traj.robot_qpos[:, :3] - traj.ghost_qpos[g_idx, :3], axis=1)
        rec.send_columns("scalars/pelvis_error_m", indexes=[frame_col, time_col],
                         columns=rr.Scalars.columns(scalars=err))
    if traj.contact_label is not None:
        for k, link in enumerate(traj.label_links):
            rec.send_columns(f"scalars/contact_label/{link}", indexes=[frame_col, time_col],
                             columns=rr.Scalars.columns(scalars=traj.contact_label[:, k].astype(np.float64)))
    for name, v in traj.series.items():
        ok = np.isfinite(v)
        if ok.any():
            rec.send_columns(f"scalars/{name}", indexes=[rr.TimeColumn("frame", sequence=np.flatnonzero(ok)),
                                                         rr.TimeColumn("time", duration=np.flatnonzero(ok) / traj.fps)],
                             columns=rr.Scalars.columns(scalars=v[ok]))
    has_forces = forces and traj.contact_force is not None and traj.hand_link_pos is not None
    if has_forces:
        assert traj.contact_force is not None and traj.hand_link_pos is not None
        for side in names.SIDES:
            cols = [k for k, link in enumerate(names.HAND_CONTACT_LINKS) if link.startswith(side)]
            total = np.linalg.norm(traj.contact_force[:, cols], axis=2).sum(axis=1)
            rec.send_columns(f"scalars/contact_force_n/{side}", indexes=[frame_col, time_col],
                             columns=rr.Scalars.columns(scalars=total))
        for i in np.flatnonzero(np.abs(traj.contact_force).sum(axis=(1, 2)) > 0):
            rec.set_time("frame", sequence=int(i))
            rec.set_time("time", duration=float(i) / traj.fps)
            rec.log("world/contact_forces", rr.Arrows3D(origins=traj.hand_link_pos[i],
                                                        vectors=traj.contact_force[i] * FORCE_SCALE_M_PER_N))
            touching = np.abs(traj.contact_force[i]).sum(axis=1) > 0
            rec.log("world/contact_points", rr.Points3D(traj.hand_link_pos[i][touching], radii=0.01))
    rec.flush()
    rec.disconnect()
    n_obj = sum(is_object.values())
    return RecordingStats(out, f, len(shown) - n_obj, n_obj, has_ghost, has_forces)
