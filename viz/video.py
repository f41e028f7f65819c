"""Offscreen videos of trajectories: the robot and its object, the reference as a
translucent ghost, hand contact forces as arrows.

A :class:`Trajectory` holds what one clip needs, at its own frame rate:

* ``robot_qpos (F, 60)``: root xyz (m, world), root wxyz, ``names.ROBOT_JOINTS`` (rad);
* ``object_pose (F, 7)``: x y z (m, world), qw qx qy qz;
* optionally ``contact_force (F, 24, 3)``: net force (N, world) each hand link of
  ``names.HAND_CONTACT_LINKS`` exerts on the object, drawn as an arrow anchored at
  ``hand_link_pos (F, 24, 3)`` (m, world; computed by forward kinematics when absent);
* optionally a ghost (``ghost_qpos (G, 60)``, ``ghost_object_pose (G, 7)``): the
  reference the clip tracks, indexed by the same frame number (rollouts start at
  the reference's first frame and run at its rate), clamped at its last frame.

Builders: :func:`reference_trajectory` (a robot trajectory read through its schema,
`schemas.trajectory.BodyTrajectory`: ``qpos (T, 36)``, ``finger_qpos (T, 24)``,
``object_pose``, attrs ``fps``/``object``) and :func:`episode_trajectory` (one episode
of an ``export`` artifact, `schemas.export.Rollouts`: its rows ``start:stop``).
They live in :mod:`viz.trajectory`, the MP4 and image encoders in :mod:`viz.encode`;
this module re-exports both with the renderer.

The scene is the full visual model (``models.scene.build(object=..., table=False)``,
meshes included). The ghost is the *same* compiled model posed by a second
``MjData``; its dynamic geoms are appended to the render scene with
``mjv_addGeoms`` and made translucent. One model keeps the mesh ids of the added
geoms valid for the renderer's GL context (a second, different model would need
its own context), leaves the physical scene untouched (no second robot in qpos,
no extra contacts) and costs one extra ``mj_kinematics`` per frame.

Arrows: ``mjv_connector`` arrows in the user part of the scene, length
:data:`FORCE_SCALE_M_PER_N` (1 cm per N) clipped to :data:`FORCE_MAX_LEN_M`
(0.25 m); forces under :data:`FORCE_MIN_N` are not drawn.

GL: importing this module selects the backend (:func:`ensure_gl`: ``MUJOCO_GL`` if
set, else ``egl`` where an NVIDIA device is present, else ``osmesa``), so import it
before anything imports ``mujoco``. Renderers are always closed explicitly.
``quality="auto"`` drops shadows, the floor reflection and multisampling on OSMesa
(:func:`resolve_quality`): on a loaded 2-core CPU the G1 + box at 640x480 renders at
~11 frames/s that way (about 4 with the ghost) against ~1.8 with them.

MP4: H.264, yuv420p, through ``imageio-ffmpeg`` (its wheel bundles ffmpeg).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from viz.render import CameraConfig, Renderer, default_gl_backend, ensure_gl

ensure_gl()  # importing this module means rendering: choose GL before models.robot imports mujoco

from models.robot import names  # noqa: E402
from viz.encode import encode_image, encode_mp4, write_mp4  # noqa: E402
from viz.trajectory import (  # noqa: E402
    FORCE_SCALE_M_PER_N,
    GHOST_RGBA,
    Trajectory,
    episode_trajectory,
    follow_camera,
    frame_indices,
    plan_trajectory,
    reference_trajectory,
)

__all__ = [
    "FORCE_SCALE_M_PER_N",
    "FORCE_MAX_LEN_M",
    "FORCE_MIN_N",
    "GHOST_RGBA",
    "VIDEO_CAMERA",
    "Trajectory",
    "RenderStats",
    "VideoRenderer",
    "resolve_quality",
    "default_gl_backend",
    "ensure_gl",
    "reference_trajectory",
    "plan_trajectory",
    "episode_trajectory",
    "frame_indices",
    "follow_camera",
    "write_mp4",
    "render_video",
    "encode_mp4",
    "encode_image",
]

log = logging.getLogger(__name__)

FORCE_MAX_LEN_M = 0.25
FORCE_MIN_N = 0.5
FORCE_RGBA = (0.95, 0.15, 0.1, 1.0)
#: the free camera of videos: whole body and object in view; ``lookat`` x, y follow the clip
VIDEO_CAMERA = CameraConfig(lookat=(0.0, 0.0, 0.6), distance=3.2, azimuth=145.0, elevation=-22.0)


@dataclass
class RenderStats:
    frames: int = 0
    seconds: float = 0.0
    ghost_geoms: int = 0  # translucent geoms added over all frames
    arrows: int = 0  # force arrows drawn over all frames
    path: str | None = None
    width: int = 0
    height: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0


def resolve_quality(quality: str = "auto") -> str:
    """``fast`` (no shadows, no floor reflection, no multisampling) or ``full`` (the model's settings).

    ``auto`` is ``fast`` on OSMesa, where shadows and reflections dominate: the G1 + box at
    640x480 measured 1.2 frames/s full vs 11.7 fast on a loaded 2-core machine; ``full`` elsewhere.
    """
    if quality == "auto":
        return "fast" if os.environ.get("MUJOCO_GL", default_gl_backend()) == "osmesa" else "full"
    if quality not in ("fast", "full"):
        raise ValueError(f"quality must be auto, fast or full, not {quality!r}")
    return quality


class VideoRenderer:
    """Renders frames of trajectories of one object's scene; a context manager (closes the GL context).

    The scene is built once per object (``models.scene.build(object=..., table=False)``);
    ``quality`` is ``auto``, ``fast`` or ``full`` (:func:`resolve_quality`).
    """

    def __init__(self, object_name: str | None, width: int = 640, height: int = 480,
                 camera: CameraConfig | None = None, quality: str = "auto"):
        import mujoco

        from models import scene as scene_mod

        t0 = time.perf_counter()
        self.scene = scene_mod.build(object=object_name, table=False)
        self.model = self.scene.model
        log.info("render scene (%s) built in %.2fs", object_name, time.perf_counter() - t0)
        self.has_object = object_name is not None
        self.obj_adr = self.scene.object_qpos_adr if self.has_object else None
        self.width, self.height = int(width), int(height)
        gl = self.model.vis.global_
        gl.offwidth, gl.offheight = max(int(gl.offwidth), self.width), max(int(gl.offheight), self.height)
        self.quality = resolve_quality(quality)
        if self.quality == "fast":
            self.model.vis.quality.offsamples = 0  # no multisampling (read when the GL context is made)
        self.camera = camera or VIDEO_CAMERA
        self.data = mujoco.MjData(self.model)
        self.ghost = mujoco.MjData(self.model)
        for d in (self.data, self.ghost):
            mujoco.mj_resetDataKeyframe(self.model, d, self.model.key("home").id)
        self._hand_bodies = np.array([self.model.body(b).id for b in names.HAND_CONTACT_LINKS])
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._renderer = Renderer(self.model, width=self.width, height=self.height)
        self._renderer.__enter__()

    def __enter__(self) -> VideoRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _pose(self, d: Any, qpos: NDArray[np.float64], obj: NDArray[np.float64] | None) -> None:
        import mujoco

        d.qpos[: names.NQ_ROBOT] = qpos
        if self.has_object and obj is not None:
            d.qpos[self.obj_adr: self.obj_adr + 7] = obj
        mujoco.mj_kinematics(self.model, d)

    def _add_ghost(self, scn: Any) -> int:
        import mujoco

        n0 = scn.ngeom
        mujoco.mjv_addGeoms(self.model, self.ghost, self._opt, self._pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
        for i in range(n0, scn.ngeom):
            g = scn.geoms[i]
            g.rgba[:3] = 0.45 * np.asarray(g.rgba[:3]) + 0.55 * np.asarray(GHOST_RGBA[:3])
            g.rgba[3] = GHOST_RGBA[3]
            g.segid = -1
        return scn.ngeom - n0

    def _add_arrows(self, scn: Any, anchors: NDArray[np.float64], forces: NDArray[np.float64]) -> int:
        import mujoco

        n = 0
        mag = np.linalg.norm(forces, axis=1)
        for p, f, m in zip(anchors, forces, mag):
            if m < FORCE_MIN_N or scn.ngeom >= scn.maxgeom:
                continue
            length = min(FORCE_MAX_LEN_M, FORCE_SCALE_M_PER_N * m)
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.asarray(FORCE_RGBA, np.float32))
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.008, p, p + f / m * length)
            g.category = mujoco.mjtCatBit.mjCAT_DECOR
            scn.ngeom += 1
            n += 1
        return n

    def frames(self, traj: Trajectory, *, fps: float = 25.0, seconds: float | None = None, start_s: float = 0.0,
               camera: str | CameraConfig | None = "follow", ghost: bool = True, forces: bool = True,
               stats: RenderStats | None = None) -> Iterator[NDArray[np.uint8]]:
        """RGB frames ``(height, width, 3)`` of ``traj`` at ``fps``.

        ``camera``: ``"follow"`` (free camera tracking the robot and object), ``"fixed"`` (free camera
        at the trajectory's mean look-at), a ``CameraConfig``, or a camera name of the model.
        """
        import mujoco

        if self._renderer is None:
            raise RuntimeError("VideoRenderer is closed")
        if isinstance(camera, str) and camera not in ("follow", "fixed"):
            cams = [self.model.camera(i).name for i in range(self.model.ncam)]
            if camera not in cams:
                raise ValueError(f"unknown camera {camera!r}: use follow, fixed or a model camera ({cams or 'none'})")
        stats = stats if stats is not None else RenderStats()
        stats.width, stats.height = self.width, self.height
        idx = frame_indices(traj.frames, traj.fps, fps, seconds, start_s)
        look = follow_camera(traj, self.camera)
        if camera == "fixed":
            look[:] = look[idx].mean(axis=0)
        anchors = traj.hand_link_pos
        if forces and traj.contact_force is not None and anchors is None:
            anchors = np.empty_like(traj.contact_force)
            for i in idx:  # forward kinematics of the hand links where they are needed
                self._pose(self.data, traj.robot_qpos[i], None)
                anchors[i] = self.data.xpos[self._hand_bodies]
        r = self._renderer._renderer  # mujoco.Renderer (viz.render.Renderer owns its life cycle)
        cam = mujoco.MjvCamera()
        t0 = time.perf_counter()
        for i in idx:
            obj = traj.object_pose[i] if traj.object_pose is not None else None
            self._pose(self.data, traj.robot_qpos[i], obj)
            if isinstance(camera, str) and camera not in ("follow", "fixed"):
                r.update_scene(self.data, camera=camera, scene_option=self._opt)
            else:
                cfg = camera if isinstance(camera, CameraConfig) else self.camera
                cam.type = mujoco.mjtCamera.mjCAMERA_FREE
                cam.lookat[:] = cfg.lookat if isinstance(camera, CameraConfig) else look[i]
                cam.distance, cam.azimuth, cam.elevation = cfg.distance, cfg.azimuth, cfg.elevation
                r.update_scene(self.data, camera=cam, scene_option=self._opt)
            scn = r.scene
            if self.quality == "fast":
                scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            if ghost and traj.ghost_qpos is not None:
                g = min(int(i), len(traj.ghost_qpos) - 1)
                go = traj.ghost_object_pose[g] if traj.ghost_object_pose is not None else None
                self._pose(self.ghost, traj.ghost_qpos[g], go)
                stats.ghost_geoms += self._add_ghost(scn)
            if forces and traj.contact_force is not None:
                stats.arrows += self._add_arrows(scn, anchors[i], traj.contact_force[i])
            img = r.render().copy()
            stats.frames += 1
            stats.seconds = time.perf_counter() - t0
            yield img


def render_video(traj: Trajectory, out: str | Path, *, fps: float = 25.0, width: int = 640, height: int = 480,
                 seconds: float | None = None, start_s: float = 0.0, camera: str | CameraConfig | None = "follow",
                 ghost: bool = True, forces: bool = True, quality: str = "auto") -> RenderStats:
    """Render ``traj`` to an MP4 at ``out``; returns the timing and what was drawn."""
    stats = RenderStats(path=str(out))
    with VideoRenderer(traj.object_name, width, height, quality=quality) as vr:
        write_mp4(vr.frames(traj, fps=fps, seconds=seconds, start_s=start_s, camera=camera, ghost=ghost,
                            forces=forces, stats=stats), out, fps)
    log.info("rendered %d frames in %.1fs (%.1f frames/s) -> %s", stats.frames, stats.seconds, stats.fps, out)
    return stats
