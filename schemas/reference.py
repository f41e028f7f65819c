"""The ``annotate`` artifact: a 50 Hz robot reference with body poses, velocities and contact labels.

World frame z up, metres, seconds, radians, quaternions (w, x, y, z). ``T``
frames at ``fps``; ``L`` tracked links (``links``), ``S`` sites (``sites``).
Joint columns follow ``joint_names`` (29 body joints) and
``finger_joint_names`` (24 finger joints, actuated and coupled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.approach import PHASES
from schemas.base import array, attr, from_attr
from schemas.trajectory import BodyTrajectory

__all__ = ["Reference"]

F32, F64 = np.float32, np.float64
LINKS, SITES, FINGERS = from_attr("links"), from_attr("sites"), from_attr("finger_joint_names")


@dataclass(kw_only=True)
class Reference(BodyTrajectory):
    SCHEMA = "weave.annotate/1"

    qpos: np.ndarray = array(F64, attrs={"layout": "root xyz (m), root wxyz, body joints (rad)"},
                             doc="(T, 36) pelvis pose and body joints")
    qvel: np.ndarray = array(F32, attrs={
        "layout": "root linear (world, m/s), root angular (pelvis frame, rad/s), body joints (rad/s)",
        "method": "exact derivative of the resampling interpolant (source segment slopes)"},
        doc="(T, 35) MuJoCo free-joint convention")
    finger_qpos: np.ndarray = array(F32, attrs={"joints": FINGERS}, doc="(T, 24) finger joints (rad)")
    finger_qvel: np.ndarray = array(F32, attrs={"joints": FINGERS}, doc="(T, 24) finger joint velocities (rad/s)")
    object_pose: np.ndarray = array(F32, attrs={"layout": "x y z qw qx qy qz"}, doc="(T, 7) world")
    object_vel: np.ndarray = array(F32, attrs={"layout": "linear (m/s), angular (rad/s), world"}, doc="(T, 6)")
    link_pos: np.ndarray = array(F32, attrs={"links": LINKS}, doc="(T, L, 3) tracked link origins, world")
    link_quat: np.ndarray = array(F32, attrs={"links": LINKS, "convention": "wxyz"},
                                  doc="(T, L, 4) tracked link orientations")
    link_vel: np.ndarray = array(F32, attrs={"links": LINKS, "method": "central differences"}, optional=True,
                                 doc="(T, L, 3) link linear velocities (m/s)")
    site_pos: np.ndarray = array(F32, attrs={"sites": SITES}, doc="(T, S, 3) fingertip and palm sites, world")
    site_quat: np.ndarray = array(F32, attrs={"sites": SITES}, optional=True, doc="(T, S, 4) site orientations")
    contact_distance: np.ndarray = array(F32, attrs={"links": LINKS, "units": "m"}, optional=True,
                                         doc="(T, L) signed distance of each link to the object surface")
    contact_label: np.ndarray = array(np.int8, attrs={"links": LINKS, "values": "1 contact, 0 ambiguous, -1 far"},
                                      doc="(T, L) labels in {-1, 0, 1}")
    hand_expected_contact: np.ndarray = array(bool, attrs={"hands": ["left", "right"]},
                                              doc="(T, 2) left, right palm label == 1")
    phase: np.ndarray = array(np.int8, attrs={"values": PHASES}, optional=True,
                              doc="(T,) walk-up prefix, interaction, or a carry re-made as the G1's walk")

    fps: float = attr(doc="frame rate (Hz)")
    object: str = attr(doc="library object name")
    clip: str = attr(doc="the captured clip this reference derives from")
    split: str = attr("train", doc="train | test")
    links: list = attr([], doc="tracked link names (L)")
    sites: list = attr([], doc="site names (S)")
    joint_names: list = attr([], doc="body joint names (29)")
    finger_joint_names: list = attr([], doc="finger joint names (24)")
    seam_index: int = attr(0, doc="first interaction frame")
    source_fps: float | None = attr(None, doc="frame rate of the approach artifact it was resampled from")
    delta_contact_m: float = attr(0.02, doc="label 1 at or below this distance (m)")
    delta_far_m: float = attr(0.10, doc="label -1 above this distance (m)")
    backend: str | None = attr(None, doc="walk-up backend")
    interaction_tempo: float = attr(1.0, doc="the interaction played at this fraction of its captured speed")
    quat_convention: str = attr("wxyz")
    frame: str = attr("world, z up, metres")

    @property
    def frames(self) -> int:
        return len(self.qpos)
