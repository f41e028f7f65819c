"""What a video shows, at the clip's own frame rate: a :class:`Trajectory` (robot, object, contact
forces, the reference as a ghost) and its builders from artifacts, the output frame times and the
follow camera. Shapes, units and frames: :mod:`viz.video`.

Importing this module selects the GL backend (:func:`viz.render.ensure_gl`) before the robot model
imports ``mujoco``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from viz.render import CameraConfig, ensure_gl

ensure_gl()  # before models.kinematics imports mujoco

from models.kinematics import RobotKinematics, full_qpos  # noqa: E402
from models.robot import names  # noqa: E402
from schemas import ArtifactSource  # noqa: E402
from schemas.export import Rollouts  # noqa: E402
from schemas.plan import Plan  # noqa: E402
from schemas.trajectory import BodyTrajectory  # noqa: E402

__all__ = ["FORCE_SCALE_M_PER_N", "GHOST_RGBA", "Trajectory",
           "reference_trajectory", "plan_trajectory", "episode_trajectory", "frame_indices",
           "follow_camera"]

log = logging.getLogger(__name__)

FORCE_SCALE_M_PER_N = 0.01  # contact-force arrow length per newton, in videos and recordings
GHOST_RGBA = (0.35, 0.65, 1.0, 0.28)  # tint of the reference ghost (alpha < 1: translucent)


@dataclass
class Trajectory:
    """One clip to render (see the module docstring for shapes, units and frames)."""

    robot_qpos: NDArray[np.float64]
    object_pose: NDArray[np.float64] | None
    fps: float
    object_name: str | None = None
    contact_force: NDArray[np.float64] | None = None
    hand_link_pos: NDArray[np.float64] | None = None
    ghost_qpos: NDArray[np.float64] | None = None
    ghost_object_pose: NDArray[np.float64] | None = None
    title: str = ""
    contact_label: NDArray[np.int8] | None = None
    label_links: tuple[str, ...] = ()
    series: dict[str, NDArray[np.float64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.robot_qpos = np.asarray(self.robot_qpos, np.float64)
        f = len(self.robot_qpos)
        if self.robot_qpos.ndim != 2 or self.robot_qpos.shape[1] != names.NQ_ROBOT or f < 1:
            raise ValueError(f"robot_qpos has shape {self.robot_qpos.shape}, want (F>=1, {names.NQ_ROBOT})")
        if not self.fps or self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps!r}")
        if self.object_pose is not None:
            self.object_pose = np.asarray(self.object_pose, np.float64)
            if self.object_pose.shape != (f, 7):
                raise ValueError(f"object_pose has shape {self.object_pose.shape}, want ({f}, 7)")
        nh = len(names.HAND_CONTACT_LINKS)
        for k in ("contact_force", "hand_link_pos"):
            v = getattr(self, k)
            if v is not None:
                v = np.asarray(v, np.float64)
                if v.shape != (f, nh, 3):
                    raise ValueError(f"{k} has shape {v.shape}, want ({f}, {nh}, 3)")
                setattr(self, k, v)
        if self.contact_label is not None:
            self.contact_label = np.asarray(self.contact_label, np.int8)
            if self.contact_label.shape != (f, len(self.label_links)):
                raise ValueError(f"contact_label has shape {self.contact_label.shape}, want ({f}, "
                                 f"{len(self.label_links)}) (label_links)")
        for k, v in self.series.items():
            v = self.series[k] = np.asarray(v, np.float64)
            if v.shape != (f,):
                raise ValueError(f"series {k!r} has shape {v.shape}, want ({f},)")
        if self.ghost_qpos is not None:
            self.ghost_qpos = np.asarray(self.ghost_qpos, np.float64)
            if self.ghost_qpos.ndim != 2 or self.ghost_qpos.shape[1] != names.NQ_ROBOT:
                raise ValueError(f"ghost_qpos has shape {self.ghost_qpos.shape}, want (G, {names.NQ_ROBOT})")
            if self.ghost_object_pose is not None:
                self.ghost_object_pose = np.asarray(self.ghost_object_pose, np.float64)
                if self.ghost_object_pose.shape != (len(self.ghost_qpos), 7):
                    raise ValueError(f"ghost_object_pose has shape {self.ghost_object_pose.shape}")

    @property
    def frames(self) -> int:
        return len(self.robot_qpos)

    @property
    def duration_s(self) -> float:
        return (self.frames - 1) / self.fps

    def with_ghost(self, ghost: Trajectory | None) -> Trajectory:
        """A copy with ``ghost``'s robot (and object) as the translucent reference."""
        if ghost is None:
            return self
        if abs(ghost.fps - self.fps) > 1e-6:
            log.warning("ghost at %.3g fps, clip at %.3g fps: frames are matched by time", ghost.fps, self.fps)
            idx = np.clip(np.round(np.arange(self.frames) / self.fps * ghost.fps).astype(int), 0, ghost.frames - 1)
            gq, go = ghost.robot_qpos[idx], None if ghost.object_pose is None else ghost.object_pose[idx]
        else:
            gq, go = ghost.robot_qpos, ghost.object_pose
        return replace(self, ghost_qpos=gq, ghost_object_pose=go)


def reference_trajectory(ref: BodyTrajectory, *, title: str = "") -> Trajectory:
    """A robot trajectory read through its schema (`schemas.trajectory.BodyTrajectory`: ``annotate``,
    ``approach``, ``refine_hands``, ``retarget``) as a trajectory to render.

    Uses ``qpos (T, 36)`` (root xyz, root wxyz, ``names.BODY_JOINTS``), ``finger_qpos (T, 24)``
    (``names.HAND_JOINTS``), ``object_pose (T, 7)`` (None: no object drawn) and the attrs ``fps``, ``object``.
    """
    q = np.asarray(ref.qpos, np.float64)
    fq = np.asarray(ref.finger_qpos, np.float64)
    if q.ndim != 2 or q.shape[1] != 7 + len(names.BODY_JOINTS):
        raise ValueError(f"qpos has shape {q.shape}, want (T, {7 + len(names.BODY_JOINTS)})")
    if fq.shape != (len(q), len(names.HAND_JOINTS)):
        raise ValueError(f"finger_qpos has shape {fq.shape}, want ({len(q)}, {len(names.HAND_JOINTS)})")
    obj = None if ref.object_pose is None else np.asarray(ref.object_pose, np.float64)
    labels, links = _labels(ref, len(q))
    return Trajectory(robot_qpos=full_qpos(q, fq), object_pose=obj, fps=float(ref.fps or 0.0),
                      object_name=ref.object, title=title, contact_label=labels, label_links=links)


def _labels(ref: Any, frames: int) -> tuple[NDArray[np.int8] | None, tuple[str, ...]]:
    """A reference's per-link contact labels for its first ``frames`` frames (None where it has none)."""
    labels, links = getattr(ref, "contact_label", None), tuple(getattr(ref, "links", ()) or ())
    if labels is None or not links:
        return None, ()
    labels = np.asarray(labels, np.int8)
    if len(labels) < frames or labels.shape[1:] != (len(links),):
        return None, ()
    return labels[:frames], links


def plan_trajectory(plan: Plan, *, title: str = "") -> Trajectory:
    """The trajectory a ``feasible`` plan executed (`schemas.plan.Plan`), with its kinematic reference as
    the ghost and the executed hand-link contact forces (arrows at the links' forward-kinematics positions).

    Uses ``exec_qpos (E, 36)``, ``exec_finger_qpos (E, 24)``, ``exec_object_pose (E, 7)`` and
    ``contact_force (E, H, 3)`` (N, world; ``H`` = ``names.HAND_CONTACT_LINKS``).
    """
    q = full_qpos(np.asarray(plan.exec_qpos, np.float64), np.asarray(plan.exec_finger_qpos, np.float64))
    hand = RobotKinematics(links=names.HAND_CONTACT_LINKS, sites=())(q).link_pos
    labels, links = _labels(plan, len(q))
    traj = Trajectory(robot_qpos=q, object_pose=np.asarray(plan.exec_object_pose, np.float64),
                      fps=float(plan.fps or 0.0), object_name=plan.object,
                      contact_force=np.asarray(plan.contact_force, np.float64), hand_link_pos=hand, title=title,
                      contact_label=labels, label_links=links)
    return traj.with_ghost(reference_trajectory(plan))


def episode_trajectory(art: ArtifactSource, episode: str | Mapping[str, Any], *,
                       reference: Trajectory | None = None, episodes: Any = None) -> Trajectory:
    """One episode of an ``export`` artifact (`schemas.export.Rollouts`), its rows read without loading the
    whole dataset.

    ``episode`` is a name from the ``episodes`` table's ``episode`` column (``episodes``: that table, when
    already read) or a row of it (``start``, ``stop``, ``object``, ``episode``); ``reference`` (the
    reference trajectory it tracked) becomes the ghost.
    """
    if isinstance(episode, str):
        idx = episodes if episodes is not None else Rollouts.read_index(art).episodes
        sel = idx[idx["episode"] == episode]
        if sel.empty:
            some = ", ".join(map(str, idx["episode"].head(5)))
            raise KeyError(f"no episode {episode!r} (of {len(idx)}; e.g. {some})")
        row = sel.iloc[0].to_dict()
    else:
        row = dict(episode)
    meta = Rollouts.read(art, only=())
    fps = float(meta.fps)
    ep = Rollouts.read_episode(art, int(row["start"]), int(row["stop"]))
    labels = np.asarray(ep.ref_contact_label)
    ok = labels.shape == (len(ep.robot_qpos), len(names.TRACKED_LINKS))
    traj = Trajectory(robot_qpos=ep.robot_qpos, object_pose=ep.object_pose, fps=fps, object_name=row.get("object"),
                      contact_force=ep.contact_force, hand_link_pos=ep.hand_link_pos,
                      title=str(row.get("episode", "")), contact_label=labels if ok else None,
                      label_links=tuple(names.TRACKED_LINKS) if ok else (),
                      series=_reward_series(ep, meta) if row.get("source", "policy") == "policy" else {})
    return traj.with_ghost(reference)


def _reward_series(ep: Any, meta: Rollouts) -> dict[str, NDArray[np.float64]]:
    """A policy episode's ``reward/<term>`` per frame and their sum ``reward/total``; NaN in frame 0, which no
    step led to."""
    r = np.asarray(ep.rewards, np.float64)
    if r.ndim != 2 or r.shape[1] != len(meta.reward_names):
        return {}
    r = r.copy()
    r[0] = np.nan
    out = {f"reward/{k}": r[:, j] for j, k in enumerate(meta.reward_names)}
    out["reward/total"] = r.sum(axis=1)
    return out


def frame_indices(n_frames: int, src_fps: float, fps: float, seconds: float | None = None,
                  start_s: float = 0.0) -> NDArray[np.int64]:
    """Source frame for each output frame at ``fps`` (nearest in time), from ``start_s`` for ``seconds``."""
    dur = (n_frames - 1) / src_fps
    start_s = min(max(0.0, start_s), dur)
    end = dur if seconds is None else min(dur, start_s + seconds)
    n_out = max(1, int(math.floor((end - start_s) * fps + 1e-9)) + 1)
    t = start_s + np.arange(n_out) / fps
    return np.clip(np.round(t * src_fps).astype(np.int64), 0, n_frames - 1)


def follow_camera(traj: Trajectory, base: CameraConfig | None = None, smooth_s: float = 1.0) -> NDArray[np.float64]:
    """Per-frame look-at points ``(F, 3)``: the midpoint of the pelvis and the object in the
    horizontal plane (the pelvis alone without an object), at ``base.lookat`` height,
    smoothed with a moving average of ``smooth_s``."""
    base = base or CameraConfig()
    xy = traj.robot_qpos[:, :2].copy()
    if traj.object_pose is not None:
        xy = 0.5 * (xy + traj.object_pose[:, :2])
    k = max(1, int(round(smooth_s * traj.fps)))
    if k > 1 and len(xy) > 1:
        pad = np.pad(xy, ((k // 2, k - 1 - k // 2), (0, 0)), mode="edge")
        ker = np.ones(k) / k
        xy = np.stack([np.convolve(pad[:, i], ker, mode="valid") for i in range(2)], axis=1)
    return np.c_[xy, np.full(len(xy), base.lookat[2])]
