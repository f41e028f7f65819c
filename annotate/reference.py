"""Build a control-rate robot reference from a walk-up + interaction trajectory.

* Resampling to ``fps`` (`spatial.resample`): positions and joints linearly, root
  and object orientations by slerp, phase labels by nearest frame. With
  ``tempo < 1`` the captured interaction (phase 1, from its first frame on) is
  played at that fraction of its captured speed: it lasts ``1 / tempo`` times
  longer, every velocity in it is ``tempo`` times the captured one; the walk-up
  prefix (phase 0) and a re-made carry walk (phase 2, `walk.carry`) keep their
  own timing: they are the G1's own gait, balanced at the pace they were made
  (the walk's first and last ``carry_ramp_s``, in double support, ramp from the
  tempo to it: `segment_tempo`).
* Velocities are the exact derivatives of that interpolant (the slope of the
  source segment each output frame falls in; angular velocities from the
  segment's relative rotation), so integrating them reproduces the resampled
  trajectory.
* Body poses of ``names.TRACKED_LINKS`` and the fingertip/palm sites from the
  shared FK (`models.kinematics`), fingers included; link linear velocities by
  central differences of the FK positions.
* Per-link contact labels (`motion.contact.contact_labels`) from the signed
  distance of each link to the object surface: the link frame origin, and for
  each hand palm the minimum over the palm frame, palm-centre site and the five
  fingertip sites. ``hand_expected_contact (T, 2)``: left, right palm label == 1.

World frame z up, metres, seconds, quaternions (w, x, y, z).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models import objects
from models.geometry.sdf import object_sdf
from models.kinematics import FKResult, RobotKinematics, full_qpos
from models.robot import names
from motion.contact import ContactThresholds, contact_labels, part_distances
from schemas.approach import CARRY_PHASE
from schemas.reference import Reference
from spatial.resample import ResampleGrid
from spatial.transforms import quat_conj, quat_error, quat_rotate

__all__ = ["SITES", "build_reference", "link_distances", "resample_reference", "segment_tempo"]

#: sites a reference tracks: the five fingertips and the palm centre of each hand
SITES = names.FINGERTIP_SITES + names.PALM_SITES


def _per_frame(grid: ResampleGrid, x: np.ndarray) -> np.ndarray:
    """The grid's source rate times its time-warp speed, shaped to multiply ``x (m, ...)``."""
    return (grid.src_fps * grid.speed()).reshape((-1,) + (1,) * (x.ndim - 1))


def _angvel(q: np.ndarray, grid: ResampleGrid) -> np.ndarray:
    """World angular velocity (rad/s) of the slerp interpolant at the grid's frames, ``q (n, ..., 4)``."""
    e = quat_error(q[grid.i0 + 1], q[grid.i0])
    return e * _per_frame(grid, e)


def _slope(x: np.ndarray, grid: ResampleGrid) -> np.ndarray:
    dx = x[grid.i0 + 1] - x[grid.i0]
    return dx * _per_frame(grid, dx)


def resample_reference(qpos, finger_qpos, object_pose, src_fps: float, dst_fps: float,
                       tempo: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Resampled ``qpos (n, 36), qvel (n, 35), finger_qpos/finger_qvel (n, 24), object_pose (n, 7),
    object_vel (n, 6)`` and the ``grid``; source segment ``k`` played at ``tempo[k]`` (``(n - 1,)``,
    default: all 1) times the source's speed (module docstring for the method and conventions)."""
    q = np.asarray(qpos, dtype=np.float64)
    fq = np.asarray(finger_qpos, dtype=np.float64)
    op = np.asarray(object_pose, dtype=np.float64)
    g = ResampleGrid.warped(len(q), src_fps, dst_fps, np.ones(len(q) - 1) if tempo is None else tempo)
    rq = g.slerp(q[:, 3:7])
    qo = np.c_[g.lerp(q[:, :3]), rq, g.lerp(q[:, 7:])]
    w_world = _angvel(q[:, 3:7], g)
    qvel = np.c_[_slope(q[:, :3], g), quat_rotate(quat_conj(rq), w_world), _slope(q[:, 7:], g)]
    obj = np.c_[g.lerp(op[:, :3]), g.slerp(op[:, 3:7])]
    obj_vel = np.c_[_slope(op[:, :3], g), _angvel(op[:, 3:7], g)]
    return {"qpos": qo, "qvel": qvel, "finger_qpos": g.lerp(fq), "finger_qvel": _slope(fq, g),
            "object_pose": obj, "object_vel": obj_vel, "grid": g}


def _query_points(fk: FKResult, links: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """World query points ``(T, M, 3)`` and their link index ``(M,)``: every link origin, plus each
    hand's sites counted for its palm."""
    pts, groups = [fk.link_pos], list(range(len(links)))
    for side in names.SIDES:
        palm = links.index(names.hand_name(side, "palm"))
        sel = [i for i, s in enumerate(fk.site_names) if s.startswith(names.hand_prefix(side))]
        pts.append(fk.site_pos[:, sel])
        groups += [palm] * len(sel)
    return np.concatenate(pts, axis=1), np.asarray(groups)


def link_distances(fk: FKResult, links: Sequence[str], object_pose: np.ndarray, object_name: str) -> np.ndarray:
    """Signed distance ``(T, L)`` (m) of each link to the object's surface (module docstring);
    ``object_pose (T, 7)`` world x y z qw qx qy qz."""
    pts, groups = _query_points(fk, links)
    pose = np.asarray(object_pose, dtype=np.float64)
    sdf = object_sdf(objects.get(object_name))
    return part_distances(pts, groups, len(links), pose[:, :3], pose[:, 3:7], sdf.sdf, np.zeros((2, 3)), np.inf)


def segment_tempo(phase: np.ndarray, tempo: float, ramp_frames: int) -> np.ndarray:
    """Per source segment ``(n - 1,)`` of a trajectory with ``phase (n,)`` (0 prefix, 1 captured interaction,
    2 re-made carry walk), the fraction of the source's speed it plays at: ``tempo`` between two captured
    frames, 1 in the prefix and in a walk, except the walk's first and last ``ramp_frames`` segments, which
    ramp linearly from ``tempo`` at the captured frame to 1. The captured side arrives at ``tempo`` times
    the speed the walk's blend matched, so the ramp keeps the velocity continuous at both seams (the walk
    starts and ends in double support, where a slower pace costs no balance)."""
    ph = np.asarray(phase)
    out = np.where((ph[:-1] == 1) & (ph[1:] == 1), float(tempo), 1.0)
    walk = (ph[:-1] == CARRY_PHASE) | (ph[1:] == CARRY_PHASE)
    if ramp_frames <= 0 or not walk.any() or tempo == 1.0:
        return out
    k = np.arange(len(out))
    edges = np.flatnonzero(np.diff(np.r_[0, walk.astype(np.int8), 0]))  # run starts and (exclusive) ends
    for a, b in zip(edges[::2], edges[1::2]):
        d = np.minimum(k[a:b] - a, b - 1 - k[a:b])  # segments from the run's nearer end (0 at the seam)
        out[a:b] = tempo + (1.0 - tempo) * np.minimum(1.0, d / ramp_frames)
    return out


def build_reference(qpos: np.ndarray, finger_qpos: np.ndarray, object_pose: np.ndarray, phase: np.ndarray,
                    src_fps: float, fps: float, object_name: str, clip: str, split: str,
                    thresholds: ContactThresholds | None = None, backend: str | None = None,
                    tempo: float = 1.0, carry_ramp_s: float = 0.8) -> Reference:
    """The reference of a trajectory sampled at ``src_fps``: ``qpos (n, 36)``, ``finger_qpos (n, 24)``,
    ``object_pose (n, 7)``, ``phase (n,)`` (0 prefix, 1 interaction, 2 re-made carry walk), resampled to
    ``fps``, the captured interaction at ``tempo`` times its captured speed (`segment_tempo`, with
    ``carry_ramp_s`` source seconds of ramp into and out of a re-made walk); contact labels with
    ``thresholds`` (default ``ContactThresholds()``)."""
    thresholds = thresholds if thresholds is not None else ContactThresholds()
    seg_tempo = segment_tempo(np.asarray(phase), tempo, int(round(carry_ramp_s * src_fps)))
    r = resample_reference(qpos, finger_qpos, object_pose, src_fps, fps, tempo=seg_tempo)
    g: ResampleGrid = r["grid"]
    links = tuple(names.TRACKED_LINKS)
    fk = RobotKinematics(links=links, sites=SITES)(full_qpos(r["qpos"], r["finger_qpos"]))
    d = link_distances(fk, links, r["object_pose"], object_name)
    lab = contact_labels(d, thresholds)
    palms = [links.index(names.hand_name(s, "palm")) for s in names.SIDES]
    ph = g.nearest(np.asarray(phase))
    seam = int(np.argmax(ph >= 1)) if (ph >= 1).any() else g.n
    return Reference(
        qpos=r["qpos"], qvel=r["qvel"], finger_qpos=r["finger_qpos"], finger_qvel=r["finger_qvel"],
        object_pose=r["object_pose"], object_vel=r["object_vel"],
        link_pos=fk.link_pos, link_quat=fk.link_quat, link_vel=np.gradient(fk.link_pos, 1.0 / fps, axis=0),
        site_pos=fk.site_pos, site_quat=fk.site_quat, contact_distance=d, contact_label=lab,
        hand_expected_contact=lab[:, palms] == 1, phase=ph,
        fps=float(fps), object=object_name, clip=clip, split=split, links=list(links), sites=list(SITES),
        joint_names=list(names.BODY_JOINTS), finger_joint_names=list(names.HAND_JOINTS), seam_index=seam,
        source_fps=float(src_fps), delta_contact_m=thresholds.delta_contact_m, delta_far_m=thresholds.delta_far_m,
        backend=backend, interaction_tempo=float(tempo))
