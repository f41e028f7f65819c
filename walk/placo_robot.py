"""The G1 as a ``placo.HumanoidRobot`` (the holosoma-retargeting URDF plus sole and trunk frames).

placo's humanoid tools need fixed frames named ``left_foot``, ``right_foot``
(the soles) and ``trunk``. They are added to a copy of the holosoma G1 URDF
(``models/g1/g1_29dof.urdf``, same joint names as the MJCF): the soles at
``SOLE_OFFSET`` (m) from each ``*_ankle_roll_link`` frame, the trunk at the
pelvis. Visual and collision elements are stripped (not needed; their mesh
paths are relative). Joint limits are overwritten with the MJCF's so that the
walk respects the ranges the simulation uses. The copy lives in a per-user
cache folder, named by the digest of its content.

placo's constructor writes two warnings straight to the process's stderr
(file descriptor 2, from C++) for frames this robot does not have and the walk
does not use (``left_hip_yaw`` for a leg-spacing measurement, the head and
camera frames for ``camera_look_at``). They are captured and logged at DEBUG
under this module's logger; anything else placo writes there is logged as a
warning.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path

import numpy as np

from models import assets
from models.kinematics import robot_model
from models.robot import names
from spatial.transforms import mat_to_quat, quat_to_mat

__all__ = ["SOLE_OFFSET", "URDF_RELATIVE", "placo_urdf", "make_robot", "mjcf_joint_limits", "placo_session",
           "set_row", "robot_row", "clip_to_joint_limits"]

log = logging.getLogger(__name__)

#: What placo's HumanoidRobot constructor prints for frames the G1 lacks and the walk never uses.
_EXPECTED_PLACO_LINES = frozenset({
    "WARNING: Can't find trunk frames in the model, can't measure leg spacing",
    "WARNING: Can't find head frames in the model, camera_look_at won't work",
})

URDF_RELATIVE = "models/g1/g1_29dof.urdf"
#: Sole frame offset (x, y, z) in metres from ``{side}_ankle_roll_link``.
SOLE_OFFSET = (0.045, 0.0, -0.035)

_EXTRA = """
  <link name="left_foot"/>
  <joint name="left_foot_fixed" type="fixed"><parent link="left_ankle_roll_link"/><child link="left_foot"/>
    <origin xyz="{x} {y} {z}" rpy="0 0 0"/></joint>
  <link name="right_foot"/>
  <joint name="right_foot_fixed" type="fixed"><parent link="right_ankle_roll_link"/><child link="right_foot"/>
    <origin xyz="{x} {y} {z}" rpy="0 0 0"/></joint>
  <link name="trunk"/>
  <joint name="trunk_fixed" type="fixed"><parent link="pelvis"/><child link="trunk"/>
    <origin xyz="0 0 0" rpy="0 0 0"/></joint>
</robot>"""


def placo_urdf() -> Path:
    """Path of the augmented URDF (written once per content digest)."""
    src = assets.holosoma_file(URDF_RELATIVE).read_text()
    txt = re.sub(r"<visual.*?</visual>|<collision.*?</collision>", "", src, flags=re.S)
    x, y, z = SOLE_OFFSET
    txt = txt.replace("</robot>", _EXTRA.format(x=x, y=y, z=z))
    digest = hashlib.sha256(txt.encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "weave-placo"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"g1_29dof_soles_{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".{np.random.randint(1 << 30)}.tmp")
        tmp.write_text(txt)
        tmp.replace(path)
    return path


@cache
def mjcf_joint_limits() -> dict[str, tuple[float, float]]:
    """``{body joint: (lo, hi)}`` in rad from the compiled MJCF."""
    m = robot_model()
    return {j: (float(m.jnt_range[m.joint(j).id, 0]), float(m.jnt_range[m.joint(j).id, 1])) for j in names.BODY_JOINTS}


def clip_to_joint_limits(rows: np.ndarray) -> int:
    """Clip the joint columns of ``rows (T, 36)`` to the MJCF range in place; returns how many values changed."""
    lim = mjcf_joint_limits()
    lo, hi = (np.array([v[k] for v in lim.values()]) for k in (0, 1))
    clipped = np.clip(rows[:, 7:], lo, hi)
    n = int((clipped != rows[:, 7:]).sum())
    rows[:, 7:] = clipped
    return n


def make_robot():
    """A fresh ``placo.HumanoidRobot`` with MJCF joint limits (not shared: it holds state)."""
    import placo

    with _stderr_lines() as printed:
        robot = placo.HumanoidRobot(str(placo_urdf()), placo.Flags.ignore_collisions)
    for line in printed:
        if line in _EXPECTED_PLACO_LINES:
            log.debug("placo: %s", line)
        else:
            log.warning("stderr while placo built the robot: %s", line)
    missing = [j for j in names.BODY_JOINTS if j not in set(robot.joint_names())]
    if missing:
        raise RuntimeError(f"{URDF_RELATIVE}: joints missing for placo: {missing}")
    for j, (lo, hi) in mjcf_joint_limits().items():
        robot.set_joint_limits(j, lo, hi)
    return robot


def set_row(robot, row: np.ndarray) -> None:
    """Put the placo robot at a ``(36,)`` row (root xyz (m), root wxyz, ``BODY_JOINTS`` (rad)), kinematics updated."""
    t = np.eye(4)
    t[:3, :3] = quat_to_mat(row[3:7])
    t[:3, 3] = row[:3]
    robot.set_T_world_fbase(t)
    for j, v in zip(names.BODY_JOINTS, row[7:]):
        robot.set_joint(j, float(v))
    robot.update_kinematics()


def robot_row(robot) -> np.ndarray:
    """The placo robot's state as a ``(36,)`` row (root xyz, root wxyz, ``BODY_JOINTS``)."""
    tb = robot.get_T_world_fbase()
    return np.r_[tb[:3, 3], mat_to_quat(tb[:3, :3]), [robot.get_joint(j) for j in names.BODY_JOINTS]]


_PLACO_LOCK = threading.Lock()
_STDERR_LOCK = threading.Lock()


@contextmanager
def _stderr_lines() -> Iterator[list[str]]:
    """Capture what native code writes to file descriptor 2 inside the block; the list fills on exit.

    The descriptor is swapped for the whole process for the duration (a constructor call), so output of
    other threads in that window is captured too; it comes back through the caller's logging.
    """
    lines: list[str] = []
    sys.stderr.flush()  # what Python code wrote before the block goes out as usual
    with _STDERR_LOCK, tempfile.TemporaryFile(mode="w+b") as tmp:
        saved = os.dup(2)
        try:
            os.dup2(tmp.fileno(), 2)
            try:
                yield lines
            finally:
                os.dup2(saved, 2)
        finally:
            os.close(saved)
        tmp.seek(0)
        lines.extend(ln for ln in tmp.read().decode(errors="replace").splitlines() if ln.strip())


@contextmanager
def placo_session(seed: int) -> Iterator[None]:
    """Run placo code deterministically: placo draws from one process-global RNG
    (e.g. configuration noise inside ``WalkTasks.reach_initial_pose``), so the
    same request gave poses up to 0.1 rad apart depending on what ran before in
    the process. This seeds it and holds a lock so threads cannot interleave
    their draws."""
    import placo

    with _PLACO_LOCK:
        placo.seed(int(seed) % (2**31))
        yield
