"""A small synthetic interaction for examples and tests: the G1 standing calmly by a box.

The pose is solved with placo (knees bent, soles flat on the floor, CoM at
``com_height`` m) so the seam is reachable; the robot stands at the origin
facing +x and the box (library ``largebox``) rests ``box_ahead_m`` in front.
An optional slow reach (``reach_rad`` on both elbows over the clip) gives the
interaction some motion. World frame z up, metres; fps 30.
"""

from __future__ import annotations

import numpy as np

from sim.robot import names
from sim.transforms import mat_to_quat

from .backend import Interaction
from .placo_robot import make_robot, placo_session

__all__ = ["standing_interaction"]


def standing_interaction(n: int = 30, com_height: float = 0.6, box_ahead_m: float = 0.75,
                         reach_rad: float = 0.0, fps: float = 30.0) -> Interaction:
    import placo

    with placo_session(0):
        robot = make_robot()
        for side in names.SIDES:
            for j, v in (("hip_pitch", -0.3), ("knee", 0.6), ("ankle_pitch", -0.3)):
                robot.set_joint(f"{side}_{j}_joint", v)
        solver = placo.KinematicsSolver(robot)
        tasks = placo.WalkTasks()
        tasks.initialize_tasks(solver, robot)
        t = np.eye(4)
        t[1, 3] = 0.11  # the left sole; the right one 0.22 m to its right
        tasks.reach_initial_pose(t, 0.22, com_height, 0.0)
    tb = robot.get_T_world_fbase()
    row = np.r_[tb[:3, 3], mat_to_quat(tb[:3, :3]), [robot.get_joint(j) for j in names.BODY_JOINTS]]
    q = np.repeat(row[None], n, axis=0)
    s = np.linspace(0.0, 1.0, n)
    for side in names.SIDES:
        q[:, 7 + names.BODY_JOINTS.index(f"{side}_elbow_joint")] -= reach_rad * s
    box = np.array([box_ahead_m, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0])
    return Interaction(q, np.zeros((n, len(names.HAND_JOINTS))), np.repeat(box[None], n, axis=0), fps, "largebox")
