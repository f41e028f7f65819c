"""The ``approach`` artifact: a walk-up prefix followed by the interaction, ending exactly at its first pose.

World frame z up, metres, seconds, radians, quaternions (w, x, y, z), at the
source's ``fps``. Rows ``0 .. P-1`` are the prefix (``phase`` 0; ``seam_index`` =
P), rows ``P ..`` the interaction from the seam frame on (``phase`` 1; 2 on the
rows of a carry re-made as the G1's walk, ``carry_info["rows"]`` offset by P). During
the prefix the fingers and the object are static at their seam values.
``footsteps``, ``path``, ``stance`` and ``zmp`` describe the planned walk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.base import array, attr, from_attr
from schemas.trajectory import BodyTrajectory

__all__ = ["Approach", "CARRY_PHASE", "PHASES"]

F32, F64 = np.float32, np.float64
#: ``phase`` of the rows of a carry re-made as the G1's walk (`walk.carry`)
CARRY_PHASE = 2
PHASES = {"0": "prefix", "1": "interaction", str(CARRY_PHASE): "carry walk (re-made, walk.carry)"}


@dataclass(kw_only=True)
class Approach(BodyTrajectory):
    SCHEMA = "weave.approach/1"

    qpos: np.ndarray = array(F64, attrs={"layout": "root xyz (m), root wxyz, BODY_JOINTS (rad)",
                                         "joints": from_attr("joint_names")}, doc="(P+T', 36) prefix then interaction")
    finger_qpos: np.ndarray = array(F32, attrs={"joints": from_attr("finger_joint_names")},
                                    doc="(P+T', 24) fingers (static at the seam values in the prefix)")
    object_pose: np.ndarray = array(F32, attrs={"layout": "x y z qw qx qy qz", "frame": "world",
                                                "prefix": "static at the seam pose"}, doc="(P+T', 7)")
    phase: np.ndarray = array(np.int8, attrs={"values": PHASES},
                              doc="(P+T',) 0 prefix, 1 interaction, 2 re-made carry walk")
    footsteps: np.ndarray = array(F32, attrs={"layout": "x y yaw side(0 left, 1 right)"}, doc="(F, 4) planned")
    path: np.ndarray = array(F32, attrs={"layout": "x y (m, world)"}, doc="(N, 2) planned path")
    stance: np.ndarray = array(bool, attrs={"feet": ["left", "right"]}, doc="(P, 2) planned stance of the prefix")
    zmp: np.ndarray = array(F32, attrs={"layout": "x y (m, world), planned"}, doc="(P, 2) planned ZMP")

    clip: str = attr(doc="the captured clip")
    split: str = attr(doc="train | test")
    fps: float = attr(doc="frame rate (Hz), the source's")
    object: str = attr(doc="library object name")
    joint_names: list = attr([], doc="body joint names (29)")
    finger_joint_names: list = attr([], doc="finger joint names (24)")
    quat_convention: str = attr("wxyz")
    frame: str = attr("world, z up, metres")
    source_stage: str = attr(doc="the stage the interaction was read from")
    seam_index: int = attr(doc="first interaction row (= prefix length P)")
    seam_source_index: int = attr(doc="the seam frame in the source clip")
    backend: str = attr(doc="walk-up backend")
    backend_version: str = attr(doc="its version")
    azimuth_index: int = attr(doc="start k of K")
    azimuths: int = attr(doc="K")
    azimuth_rad: float = attr(doc="start azimuth around the target stance (rad)")
    distance_m: float = attr(doc="start distance from the target stance (m)")
    start_xy: list = attr([], doc="start position (m, world)")
    target_xy: list = attr([], doc="target stance position (m, world)")
    heading_rad: float = attr(doc="target stance heading (rad)")
    attempt: int = attr(0, doc="the try that passed the gates")
    failed_tries: list = attr([], doc="what failed on earlier tries")
    backend_info: dict = attr({}, doc="the backend's figures (path length, duration, speed, generation time)")
    carry: str = attr("captured", doc="captured | walk (the carry re-made as the G1's walk, phase 2)")
    carry_info: dict = attr({}, doc="the carry re-make's rows, captured frames, footsteps and figures")
