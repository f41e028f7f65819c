"""Simulation rates, solver options and contact parameters: the one physics config.

Every builder (robot, hands, objects, floor, table) asks this module for the
contact parameters of a geom by its *role*, so contact physics is set in one
place and ``scene.build`` applies it to the other helpers' object geoms too.

Rates: 200 Hz physics (``timestep`` 0.005 s) and a 50 Hz control step of
``substeps`` = 4 physics steps. Integrator ``implicitfast`` (PD damping is
integrated implicitly), Newton solver.

Collision filtering (MuJoCo: two geoms may collide when
``contype1 & conaffinity2 or contype2 & conaffinity1``):

=========  =====  =======================  ==================================
role       bit    contype / conaffinity    collides with
=========  =====  =======================  ==================================
body       1      1 / 1|2|4                body (self, G1 MJCF convention:
                                           every capsule pair except parent-
                                           child and the MJCF's excludes),
                                           static, object
static     2      2 / 0                    body, hand, object (never static)
object     4      4 / 1|2|4|8              body, static, hand, other objects
hand       8      8 / 2|4|8                hand (both hands and within one
                                           hand, minus the excludes the hand
                                           builder adds), static, object
visual     -      0 / 0                    nothing
=========  =====  =======================  ==================================

Hands do not collide with the G1 body (the wrist/forearm capsules would touch
the palm at every pose); the hands touch the floor and the table because a
hand picking a box off the floor must not pass through it.

Contact parameters. Object geoms get ``priority`` 2, so every contact with an
object (hand, body, floor, table) uses the object parameters; their sliding
friction is the object's own coefficient from its spec (largebox: 0.9,
cardboard on rubber), the rest comes from ``PhysicsConfig.object``. Foot
capsules get priority 1 (G1 convention: condim 3, mu 0.6 on the floor);
robot self-collisions are frictionless (condim 1, G1 convention).

What makes a squeeze hold is the normal force (measured: with the PD target
at the surface a box fell in every contact-model variant tried; 2 cm inside, it held) and, for a real arm,
where the contacts sit relative to the object's centre of mass (see
``grasp.squeeze``); the contact model is chosen so that a steady grip does not
creep: condim 4 (torsional friction, 1 cm, resists spinning about the contact
normal), elliptic cone with impratio 10, solref 0.01 s (= 2 dt, the stiffest
safe time constant), solimp (0.95, 0.99, 5 mm). Measured on the largebox hold
(``tests/grasp/test_grasp_hold``, box displacement and rotation over 2 s after
the table vanishes): elliptic, impratio 10: 1.7 cm, 3.1 deg; elliptic,
impratio 1: 2.9 cm, 0.4 deg; pyramidal, impratio 10: 5.3 cm (fails the 5 cm
bound); pyramidal, impratio 1: 6.5 cm. The elliptic cone costs ~1.3-1.8x the
pyramidal one in single-thread steps/s (constraint solving dominates the step).
Softer hand contacts (solref up to 0.08 s, solimp down to 0.1) did not spread
the contact over the palm and held worse.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace

import mujoco

__all__ = [
    "CollisionBit",
    "GeomRole",
    "ContactParams",
    "PhysicsConfig",
    "collision_bits",
    "apply_contact",
    "apply_options",
    "CONTROL_DT",
    "TIMESTEP",
    "SUBSTEPS",
]


class CollisionBit(enum.IntFlag):
    """contype/conaffinity bits (see the module docstring for the matrix)."""

    BODY = 1
    STATIC = 2
    OBJECT = 4
    HAND = 8


class GeomRole(enum.Enum):
    """What a geom is, which decides its collision bits and contact parameters."""

    BODY = "body"  # G1 capsules and spheres (not feet)
    FOOT = "foot"  # G1 foot capsules
    HAND = "hand"  # Inspire hand palm and finger geoms
    OBJECT = "object"  # collision primitives of a manipulated object
    STATIC = "static"  # floor, table
    VISUAL = "visual"  # meshes and duplicates for rendering only


_BITS: dict[GeomRole, tuple[int, int]] = {
    GeomRole.BODY: (CollisionBit.BODY, CollisionBit.BODY | CollisionBit.STATIC | CollisionBit.OBJECT),
    GeomRole.FOOT: (CollisionBit.BODY, CollisionBit.BODY | CollisionBit.STATIC | CollisionBit.OBJECT),
    GeomRole.HAND: (CollisionBit.HAND, CollisionBit.HAND | CollisionBit.STATIC | CollisionBit.OBJECT),
    GeomRole.OBJECT: (
        CollisionBit.OBJECT,
        CollisionBit.BODY | CollisionBit.STATIC | CollisionBit.OBJECT | CollisionBit.HAND,
    ),
    GeomRole.STATIC: (CollisionBit.STATIC, 0),
    GeomRole.VISUAL: (0, 0),
}


def collision_bits(role: GeomRole) -> tuple[int, int]:
    """``(contype, conaffinity)`` of a geom with ``role``."""
    ct, ca = _BITS[role]
    return int(ct), int(ca)


@dataclass(frozen=True)
class ContactParams:
    """Per-geom contact parameters (MuJoCo units: friction is (slide, torsion [m], roll [m]))."""

    condim: int = 3
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    priority: int = 0
    margin: float = 0.0


def _grasp_contact() -> ContactParams:
    return ContactParams(
        condim=4,
        friction=(1.0, 0.01, 0.0001),
        solref=(0.01, 1.0),
        solimp=(0.95, 0.99, 0.005, 0.5, 2.0),
        priority=2,
    )


@dataclass(frozen=True)
class PhysicsConfig:
    """Rates, solver options and per-role contact parameters.

    ``timestep`` in seconds; ``substeps`` physics steps make one control step
    (``control_dt = timestep * substeps``). ``equality_solref`` is used by the
    finger mimic couplings and must stay >= 2 * timestep.
    """

    timestep: float = 0.005
    substeps: int = 4
    integrator: str = "implicitfast"
    solver: str = "newton"
    iterations: int = 10
    tolerance: float = 1e-8
    ls_tolerance: float = 0.01
    jacobian: str = "sparse"
    # 30, not MuJoCo's 20: at 20 the Newton line search stops unconverged on contact-impact steps (CPU/warp
    # equivalence scenario on this model: 178 N and 0.022 rad off MJWarp; at 30, 40 and 50 identical, 0.3 N)
    ls_iterations: int = 30
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 0
    # MuJoCo's constraint-island decomposition (on by default in 4.x). Off: the standing scene has
    # one big island (robot + feet) and the box's, and splitting costs more than it saves
    # (development comparison, on vs off in the same run: the step 4-8 % faster without).
    islands: bool = False
    body: ContactParams = field(default_factory=lambda: ContactParams(condim=1, friction=(0.6, 0.005, 0.0001)))
    foot: ContactParams = field(default_factory=lambda: ContactParams(condim=3, friction=(0.6, 0.005, 0.0001),
                                                                      priority=1))
    hand: ContactParams = field(default_factory=lambda: ContactParams(condim=4, friction=(1.0, 0.01, 0.0001),
                                                                      solref=(0.01, 1.0),
                                                                      solimp=(0.95, 0.99, 0.005, 0.5, 2.0)))
    object: ContactParams = field(default_factory=_grasp_contact)
    static: ContactParams = field(default_factory=lambda: ContactParams(condim=3, friction=(1.0, 0.005, 0.0001)))
    equality_solref: tuple[float, float] = (0.01, 1.0)

    @classmethod
    def legacy(cls) -> PhysicsConfig:
        """The configuration before the lean contact model (the benchmark's "old" side)."""
        return cls(ls_iterations=50, jacobian="auto")

    @classmethod
    def planning(cls) -> PhysicsConfig:
        """The planning model's physics: 10 ms steps, 2 per 20 ms control step (the control rate is unchanged).

        Contact and equality time constants are 0.02 s (MuJoCo's stiffest safe value, 2 steps; it would clamp
        the default 0.01 s grip contacts to it anyway). For rollouts without hand contact, whose results are
        re-checked on the full model: over 0.8 s of a walk-up under PD the pelvis stays within 1 cm of the
        full model's (``tests/models/test_robot.py``).
        """
        base = cls()
        return cls(timestep=0.01, substeps=2, equality_solref=(0.02, 1.0),
                   hand=replace(base.hand, solref=(0.02, 1.0)), object=replace(base.object, solref=(0.02, 1.0)))

    @property
    def control_dt(self) -> float:
        """Control period in seconds (0.02 s = 50 Hz by default)."""
        return self.timestep * self.substeps

    def contact(self, role: GeomRole) -> ContactParams | None:
        """Contact parameters for ``role`` (None for visual geoms)."""
        return {
            GeomRole.BODY: self.body,
            GeomRole.FOOT: self.foot,
            GeomRole.HAND: self.hand,
            GeomRole.OBJECT: self.object,
            GeomRole.STATIC: self.static,
            GeomRole.VISUAL: None,
        }[role]


TIMESTEP = PhysicsConfig().timestep
SUBSTEPS = PhysicsConfig().substeps
CONTROL_DT = PhysicsConfig().control_dt


def apply_contact(geom: mujoco.MjsGeom, role: GeomRole, cfg: PhysicsConfig) -> None:
    """Set collision bits and contact parameters of ``geom`` for ``role``.

    Visual geoms also get zero density so they carry no mass.
    """
    geom.contype, geom.conaffinity = collision_bits(role)
    p = cfg.contact(role)
    if p is None:
        geom.density = 0.0
        return
    geom.condim = p.condim
    geom.friction = list(p.friction)
    geom.solref = list(p.solref)
    geom.solimp = list(p.solimp)
    geom.priority = p.priority
    geom.margin = p.margin


_INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "rk4": mujoco.mjtIntegrator.mjINT_RK4}
_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG, "pgs": mujoco.mjtSolver.mjSOL_PGS}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
_JACOBIANS = {"auto": mujoco.mjtJacobian.mjJAC_AUTO, "sparse": mujoco.mjtJacobian.mjJAC_SPARSE,
              "dense": mujoco.mjtJacobian.mjJAC_DENSE}


def apply_options(spec: mujoco.MjSpec, cfg: PhysicsConfig) -> None:
    """Write rates and solver options into ``spec.option``."""
    if cfg.equality_solref[0] < 2 * cfg.timestep:
        raise ValueError("equality_solref time constant must be >= 2 * timestep")
    o = spec.option
    o.timestep = cfg.timestep
    o.integrator = _INTEGRATORS[cfg.integrator]
    o.solver = _SOLVERS[cfg.solver]
    o.iterations = cfg.iterations
    o.ls_iterations = cfg.ls_iterations
    o.tolerance = cfg.tolerance
    o.ls_tolerance = cfg.ls_tolerance
    o.cone = _CONES[cfg.cone]
    o.jacobian = _JACOBIANS[cfg.jacobian]
    o.impratio = cfg.impratio
    o.noslip_iterations = cfg.noslip_iterations
    if cfg.islands:
        o.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    else:
        o.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
