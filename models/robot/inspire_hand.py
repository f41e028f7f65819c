"""Procedural Inspire-style dexterous hand (6 actuated + 6 coupled joints), built with MjSpec.

The hand's numbers (kinematics, couplings, primitives, masses, hand frame) are in
:mod:`models.robot.inspire_tables`; this module assembles them into an ``MjSpec``.

Dynamics
--------
Coupled joints follow their driver through joint equality constraints
``q_child = offset + mult * q_parent`` (MuJoCo ``polycoef`` = [offset, mult, 0, 0, 0],
solref from ``PhysicsConfig.equality_solref`` >= 2 dt). All finger joints get
armature 2e-3 kg m^2: the links weigh grams, and without it the mimic
constraints ring at dt = 5 ms (measured while building the hand); it is also of the order of the
reflected inertia of the hand's lead-screw actuators seen at the joint.
Coupled joints are unlimited (their range is the image of the driver's range
and is stored for reference) so limits never fight the couplings.

Collision pairs within a hand: besides the overlapping palm/thumb-base pairs,
``NEVER_TOUCH`` lists link pairs that no joint values bring together (the
four fingers flex in parallel planes; measured clearances in
``models.robot.self_collision``); with ``HandConfig.prune_pairs`` (default)
they are excluded so that the midphase does not test them at every step.

Welded fingers (``HandConfig.welded``, the planning model of
``models.robot.g1``): every finger link's geoms and sites are fixed to the
palm body at the pose the link would have at the given actuated values
(couplings applied), so the hand is one rigid body with the same geometry,
mass and inertia (MuJoCo sums the geoms' inertias about the palm's centre of
mass): no finger joints, bodies, equalities or actuators enter the dynamics.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.physics import GeomRole, PhysicsConfig, apply_contact
from models.robot import names
from models.robot.inspire_tables import (
    ACTUATED_RANGES,
    CAPSULES,
    COUPLINGS,
    EXCLUDES,
    HUB_SIZE,
    LINKS,
    MASS,
    NEVER_TOUCH,
    PALM_BOX_HALF,
    PALM_BOX_POS,
    PALM_SITE_QUAT,
    TIPS,
    Coupling,
    Link,
    couple,
    mirror_axis,
    mirror_pos,
    mirror_quat,
)
from spatial.transforms import quat_from_axis_angle, quat_from_rpy, quat_mul, quat_normalize

__all__ = [
    "Coupling",
    "COUPLINGS",
    "NEVER_TOUCH",
    "welded_link_quats",
    "ACTUATED_RANGES",
    "HandConfig",
    "build_hand",
    "couple",
    "quat_from_rpy",
    "mirror_pos",
    "mirror_quat",
    "mirror_axis",
]


@dataclass(frozen=True)
class HandConfig:
    """Dynamics of one hand.

    ``prune_pairs``: exclude the ``NEVER_TOUCH`` link pairs. ``welded``: build
    the fingers without joints, fixed at these actuated values (6, one hand,
    ``names.HAND_LOCAL_ACTUATED`` order, rad; the module docstring).

    ``armature`` (kg m^2) on every finger joint. The 6 position actuators follow
    the body-drive rule on that armature: kp = armature * omega^2 = 7.9 N m/rad
    and kd = 2 zeta armature omega = 0.25 N m s/rad at ``natural_freq_hz`` = 10
    and ``damping_ratio`` = 1; ``effort`` (N m) is their force limit (the
    URDF's 1 N m, ~10 N at a fingertip). ``coupled_damping`` (N m s/rad) on the
    coupled joints.
    """

    armature: float = 2e-3
    natural_freq_hz: float = 10.0
    damping_ratio: float = 1.0
    effort: float = 1.0
    coupled_damping: float = 0.02
    rgba: tuple[float, float, float, float] = (0.15, 0.15, 0.17, 1.0)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    prune_pairs: bool = True
    welded: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.welded is not None and len(self.welded) != len(ACTUATED_RANGES):
            raise ValueError(f"HandConfig.welded: {len(self.welded)} values, want {len(ACTUATED_RANGES)} "
                             f"(one hand, names.HAND_LOCAL_ACTUATED order, rad)")

    @property
    def kp(self) -> float:
        """Stiffness from armature and natural frequency: armature * omega^2."""
        w = 2 * np.pi * self.natural_freq_hz
        return self.armature * w * w

    @property
    def kd(self) -> float:
        """Damping: 2 * zeta * armature * omega."""
        w = 2 * np.pi * self.natural_freq_hz
        return 2.0 * self.damping_ratio * self.armature * w


def _capsule_fromto(link: str, mirror: bool) -> tuple[NDArray[np.float64], float]:
    start, end, radius, end_is_tip = CAPSULES[link]
    a, b = np.asarray(start, float), np.asarray(end, float)
    if end_is_tip:  # pull the end back so the hemispherical cap touches the tip point
        d = b - a
        b = b - radius * d / np.linalg.norm(d)
    if mirror:
        a, b = mirror_pos(a), mirror_pos(b)
    return np.concatenate([a, b]), radius


def _add_pair(body: mujoco.MjsBody | mujoco.MjsFrame, cfg: HandConfig, name: str,
              **kw) -> tuple[mujoco.MjsGeom, mujoco.MjsGeom]:
    """A collision geom (group 3) and its visual twin (group 2)."""
    col = body.add_geom(name=name, group=3, **kw)
    apply_contact(col, GeomRole.HAND, cfg.physics)
    col.rgba = [0.2, 0.6, 0.2, 0.3]
    vis = body.add_geom(group=2, rgba=list(cfg.rgba), **kw)
    apply_contact(vis, GeomRole.VISUAL, cfg.physics)
    return col, vis


def _capsule_volume(fromto: NDArray[np.float64], r: float) -> float:
    length = float(np.linalg.norm(fromto[3:] - fromto[:3]))
    return np.pi * r * r * length + 4.0 / 3.0 * np.pi * r**3


def welded_link_quats(side: str, actuated: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """Link frame orientations (wxyz, in the parent link's frame) of one hand's finger links with every
    joint folded in at the actuated values ``actuated`` (6, ``names.HAND_LOCAL_ACTUATED`` order, rad;
    couplings applied): the welded fingers of the planning model. Keys are local body names."""
    if side not in names.SIDES:
        raise ValueError(f"side must be one of {names.SIDES}")
    joint = dict(zip(names.HAND_LOCAL_JOINTS, couple(np.asarray(actuated, dtype=np.float64))))
    mirror = side == "left"
    out = {}
    for link in LINKS:
        q0 = quat_from_rpy(link.rpy)
        axis = np.asarray(link.axis, dtype=np.float64)
        if mirror:
            q0, axis = mirror_quat(q0), mirror_axis(axis)
        out[link.body] = quat_normalize(quat_mul(q0, quat_from_axis_angle(axis * joint[link.joint])))
    return out


def build_hand(side: str, cfg: HandConfig | None = None) -> mujoco.MjSpec:
    """Build one hand as a spec whose root body ``palm`` sits at the world origin.

    Names are local (``names.HAND_LOCAL_*``); attach the ``palm`` body with the
    prefix ``names.hand_prefix(side)``. The spec holds the bodies, joints,
    coupling equalities, sites and same-hand contact excludes, but no actuators
    (the robot adds those so that ``names.ACTUATORS`` fixes their order).
    With ``cfg.welded`` it is one body, ``palm``, holding every link's geoms and the sites (module docstring).
    """
    if side not in names.SIDES:
        raise ValueError(f"side must be one of {names.SIDES}")
    cfg = cfg or HandConfig()
    mirror = side == "left"
    P = mirror_pos if mirror else (lambda p: np.asarray(p, dtype=np.float64))
    Q = mirror_quat if mirror else (lambda q: np.asarray(q, dtype=np.float64))
    A = mirror_axis if mirror else (lambda a: np.asarray(a, dtype=np.float64))

    spec = mujoco.MjSpec()
    spec.modelname = f"inspire_hand_{side}"
    spec.compiler.degree = False
    bodies: dict[str, mujoco.MjsBody] = {}

    palm = spec.worldbody.add_body(name="palm")
    bodies["palm"] = palm
    box, _ = _add_pair(palm, cfg, "palm_collision", type=mujoco.mjtGeom.mjGEOM_BOX,
                       pos=P(PALM_BOX_POS), size=list(PALM_BOX_HALF))
    box.density = MASS["palm"] / (8.0 * float(np.prod(PALM_BOX_HALF)))
    site_pos = np.array(PALM_BOX_POS) - np.array([PALM_BOX_HALF[0], 0.0, 0.0])
    palm.add_site(name=names.HAND_LOCAL_PALM_SITE, pos=P(site_pos), quat=list(PALM_SITE_QUAT),
                  size=[0.006, 0, 0], rgba=[0.9, 0.2, 0.2, 1.0], group=4)

    ranges = dict(zip(names.HAND_LOCAL_ACTUATED, ACTUATED_RANGES))
    couplings = {c.child: c for c in COUPLINGS}
    if cfg.welded is not None:  # links as frames of the palm body (module docstring)
        frames: dict[str, mujoco.MjsBody | mujoco.MjsFrame] = {"palm": palm}
        quats = welded_link_quats(side, cfg.welded)
        for link in LINKS:
            frames[link.body] = frames[link.parent].add_frame(pos=P(link.pos), quat=quats[link.body])
            _add_link_geoms(frames[link.body], link, cfg, mirror)
        _add_tip_sites(frames, P)
        return spec
    for link in LINKS:
        parent = bodies[link.parent]
        body = parent.add_body(name=link.body, pos=P(link.pos), quat=Q(quat_from_rpy(link.rpy)))
        bodies[link.body] = body
        j = body.add_joint(name=link.joint, type=mujoco.mjtJoint.mjJNT_HINGE, axis=A(link.axis))
        j.armature = cfg.armature
        if link.joint in ranges:
            j.range = list(ranges[link.joint])
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        else:
            c = couplings[link.joint]
            lo, hi = ranges[c.parent]
            j.range = sorted([c.offset + c.mult * lo, c.offset + c.mult * hi])
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            j.damping = [cfg.coupled_damping, 0.0, 0.0]
        _add_link_geoms(body, link, cfg, mirror)

    _add_tip_sites(bodies, P)

    for c in COUPLINGS:
        e = spec.add_equality(name=f"{c.child}_coupling", type=mujoco.mjtEq.mjEQ_JOINT,
                              objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=c.child, name2=c.parent)
        e.data[:5] = [c.offset, c.mult, 0.0, 0.0, 0.0]
        e.solref = list(cfg.physics.equality_solref)

    for b1, b2 in EXCLUDES:
        spec.add_exclude(bodyname1=b1, bodyname2=b2)
    if cfg.prune_pairs:
        for b1, b2, _ in NEVER_TOUCH:
            spec.add_exclude(bodyname1=b1, bodyname2=b2)
    return spec


def _add_tip_sites(holders: Mapping[str, mujoco.MjsBody | mujoco.MjsFrame],
                   P: Callable[[tuple[float, float, float]], NDArray[np.float64]]) -> None:
    """The fingertip sites (``TIPS``) on their links' bodies (or, welded, their frames); ``P`` maps a
    right-hand position to this hand's (mirrored for the left)."""
    for tip, (link, pos) in TIPS.items():
        holders[link].add_site(name=tip, pos=P(pos), size=[0.004, 0, 0], rgba=[0.2, 0.4, 0.9, 1.0], group=4)


def _add_link_geoms(body: mujoco.MjsBody | mujoco.MjsFrame, link: Link, cfg: HandConfig, mirror: bool) -> None:
    """The link's collision capsule and visual twin (the thumb's yaw hub: a visual sphere carrying its mass)."""
    if link.body == "thumb_proximal_base":
        hub = body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[HUB_SIZE, 0, 0], group=2, rgba=list(cfg.rgba))
        apply_contact(hub, GeomRole.VISUAL, cfg.physics)
        hub.density = MASS[link.body] / (4.0 / 3.0 * np.pi * HUB_SIZE**3)
        return
    fromto, r = _capsule_fromto(link.body, mirror)
    col, _ = _add_pair(body, cfg, f"{link.body}_collision", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       fromto=fromto, size=[r, 0, 0])
    col.density = MASS[link.body] / _capsule_volume(fromto, r)
