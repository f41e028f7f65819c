"""Tables of the Inspire-style hand: kinematics, couplings, collision primitives, masses (metres, radians, kg).

Source and why
--------------
Kinematics follow dex-urdf's ``robots/hands/inspire_hand/inspire_hand_right.urdf``
(dexsuite/dex-urdf, MIT). Unitree's ``g1_description/inspire_hand/DFQ_*_hand.urdf``
(BSD-3) has the same link geometry (joint origins agree to the digit) but
different ranges and couplings:

===============================  ===========================  ==========================
quantity                         dex-urdf (used here)         Unitree DFQ
===============================  ===========================  ==========================
thumb yaw / pitch range (rad)    [0, 1.308] / [0, 0.6]        [-0.1, 1.3] / [-0.1, 0.6]
finger proximal range (rad)      [0, 1.47]                    [0, 1.7]
finger intermediate              1.06399 q - 0.04545          1.0 q
thumb intermediate / distal      1.334 q / 0.667 q            1.6 q / 2.4 q
===============================  ===========================  ==========================

dex-urdf is used because its couplings are consistent with its own joint
limits (1.334 * 0.6 = 0.80 and 0.667 * 0.6 = 0.40 are exactly the URDF limits
of the thumb intermediate and distal joints; 1.06399 * 1.47 - 0.04545 = 1.52 <
1.56), i.e. they look fitted to the real linkage; Unitree's thumb ratios drive
the coupled joints past that file's own limits (1.6 * 0.6 = 0.96 > 0.8 and
2.4 * 0.6 = 1.44 > 1.2), so one of its numbers must be wrong. The mount on the
G1 wrist is Unitree's (see ``models.robot.g1``). Only numbers (origins, axes,
ranges, ratios) are taken from the URDF; the geometry here is primitives.

Hand frame (the URDF ``hand_base_link``), metres and radians
-------------------------------------------------------------
Origin at the wrist flange; fingers point along -y; the palm faces -x (the
side the fingers flex towards); the fingers spread along z, index at
z = -32 mm and pinky at +25 mm for the right hand, thumb on the -z side.
The left hand is the exact mirror through the hand's x-y plane: positions
(x, y, -z), quaternions (w, -x, -y, z), hinge axes (-ax, -ay, az), so equal
joint values give mirrored poses.

Geometry and masses
-------------------
Collision: a box palm (flat from the wrist flange to the finger roots), one
capsule per finger link, ending so that the capsule's cap reaches the URDF tip
point. Visual
duplicates (group 2, no contact, no mass) let the hand render next to the G1
meshes. Masses total 0.50 kg per hand (the real RH56 hand is ~0.5 kg; the
URDF's 0.19 kg leaves out its six linear actuators, which sit in the palm):
palm 0.39 kg, finger proximal 12 g, intermediate 10 g, thumb 4/10/6/5 g.
Inertia follows from the primitives at uniform density per link.

Sites: ``{finger}_tip`` at the URDF tip points (link frame, no rotation) and
``palm_center`` at the centre of the palm face, oriented with **z along the
palm normal (out of the palm), x along the fingers**; that orientation is the
same in both hand frames (not mirrored), so the site's z and x axes mean the
same thing for both hands.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.robot import names

__all__ = [
    "Coupling", "COUPLINGS", "ACTUATED_RANGES", "couple", "mirror_pos", "mirror_quat", "mirror_axis",
    "Link", "LINKS", "TIPS", "CAPSULES", "PALM_BOX_POS", "PALM_BOX_HALF", "HUB_SIZE", "MASS", "EXCLUDES",
    "FINGERS", "NEVER_TOUCH", "PALM_SITE_QUAT",
]


def mirror_pos(p: ArrayLike) -> NDArray[np.float64]:
    """Mirror a hand-frame position through the x-y plane: (x, y, -z)."""
    return np.asarray(p, dtype=np.float64) * np.array([1.0, 1.0, -1.0])


def mirror_quat(q: ArrayLike) -> NDArray[np.float64]:
    """Mirror a hand-frame rotation (wxyz) through the x-y plane: (w, -x, -y, z)."""
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, 1.0])


def mirror_axis(a: ArrayLike) -> NDArray[np.float64]:
    """Mirror a hinge axis through the x-y plane: (-ax, -ay, az) (axes are pseudo-vectors)."""
    return np.asarray(a, dtype=np.float64) * np.array([-1.0, -1.0, 1.0])


class Coupling(NamedTuple):
    """``q[child] = offset + mult * q[parent]`` (rad), names local to one hand."""

    child: str
    parent: str
    mult: float
    offset: float


#: dex-urdf mimic couplings, in ``names.HAND_LOCAL_COUPLED`` order.
COUPLINGS: Final = (
    Coupling("thumb_intermediate_joint", "thumb_proximal_pitch_joint", 1.334, 0.0),
    Coupling("thumb_distal_joint", "thumb_proximal_pitch_joint", 0.667, 0.0),
    Coupling("index_intermediate_joint", "index_proximal_joint", 1.06399, -0.04545),
    Coupling("middle_intermediate_joint", "middle_proximal_joint", 1.06399, -0.04545),
    Coupling("ring_intermediate_joint", "ring_proximal_joint", 1.06399, -0.04545),
    Coupling("pinky_intermediate_joint", "pinky_proximal_joint", 1.06399, -0.04545),
)
assert tuple(c.child for c in COUPLINGS) == names.HAND_LOCAL_COUPLED

#: Ranges (rad) of the actuated joints, in ``names.HAND_LOCAL_ACTUATED`` order.
ACTUATED_RANGES: Final = (
    (0.0, 1.308),
    (0.0, 0.6),
    (0.0, 1.47),
    (0.0, 1.47),
    (0.0, 1.47),
    (0.0, 1.47),
)


def couple(actuated: ArrayLike) -> NDArray[np.float64]:
    """Map actuated finger values to all finger joints (rad).

    ``actuated`` has trailing size 6 (one hand, ``names.HAND_LOCAL_ACTUATED``
    order) or 12 (both hands, ``names.HAND_ACTUATED`` order); the result has
    trailing size 12 (``names.HAND_LOCAL_JOINTS``) or 24 (``names.HAND_JOINTS``).
    Leading dimensions are kept.
    """
    a = np.asarray(actuated, dtype=np.float64)
    n = a.shape[-1]
    if n == 12:
        return np.concatenate([couple(a[..., :6]), couple(a[..., 6:])], axis=-1)
    if n != 6:
        raise ValueError(f"expected 6 or 12 actuated finger values, got {n}")
    value = {j: a[..., i] for i, j in enumerate(names.HAND_LOCAL_ACTUATED)}
    for c in COUPLINGS:
        value[c.child] = c.offset + c.mult * value[c.parent]
    return np.stack([value[j] for j in names.HAND_LOCAL_JOINTS], axis=-1)


# ---- kinematic table of the RIGHT hand (dex-urdf numbers) ---------------------


class Link(NamedTuple):
    """One finger link: its joint (origin in the parent frame, URDF fixed-axis rpy, hinge axis)."""

    body: str
    parent: str
    joint: str
    pos: tuple[float, float, float]  # joint origin in the parent frame
    rpy: tuple[float, float, float]  # URDF fixed-axis rpy of the joint origin
    axis: tuple[float, float, float]


LINKS: Final = (
    Link("thumb_proximal_base", "palm", "thumb_proximal_yaw_joint",
          (-0.01696, -0.0691, -0.02045), (1.5708, -1.5708, 0.0), (0, 0, -1)),
    Link("thumb_proximal", "thumb_proximal_base", "thumb_proximal_pitch_joint",
          (-0.0088099, 0.010892, -0.00925), (1.5708, 0.0, 2.8587), (0, 0, 1)),
    Link("thumb_intermediate", "thumb_proximal", "thumb_intermediate_joint",
          (0.04407, 0.034553, -0.0008), (0, 0, 0), (0, 0, 1)),
    Link("thumb_distal", "thumb_intermediate", "thumb_distal_joint",
          (0.020248, 0.010156, -0.0012), (0, 0, 0), (0, 0, 1)),
    Link("index_proximal", "palm", "index_proximal_joint",
          (0.00028533, -0.13653, -0.032268), (-3.1067, 0, 0), (0, 0, 1)),
    Link("index_intermediate", "index_proximal", "index_intermediate_joint",
          (-0.0026138, 0.032026, -0.001), (0, 0, 0), (0, 0, 1)),
    Link("middle_proximal", "palm", "middle_proximal_joint",
          (0.00028533, -0.1371, -0.01295), (-3.1416, 0, 0), (0, 0, 1)),
    Link("middle_intermediate", "middle_proximal", "middle_intermediate_joint",
          (-0.0024229, 0.032041, -0.001), (0, 0, 0), (0, 0, 1)),
    Link("ring_proximal", "palm", "ring_proximal_joint", (0.00028533, -0.13691, 0.0062872), (3.0892, 0, 0), (0, 0, 1)),
    Link("ring_intermediate", "ring_proximal", "ring_intermediate_joint",
          (-0.0024229, 0.032041, -0.001), (0, 0, 0), (0, 0, 1)),
    Link("pinky_proximal", "palm", "pinky_proximal_joint",
          (0.00028533, -0.13571, 0.025488), (3.0369, 0, 0), (0, 0, 1)),
    Link("pinky_intermediate", "pinky_proximal", "pinky_intermediate_joint",
          (-0.0024229, 0.032041, -0.001), (0, 0, 0), (0, 0, 1)),
)

#: URDF tip points (link frame of the last link of each finger).
TIPS: Final = {
    "thumb_tip": ("thumb_distal", (0.0202, 0.0140, -0.006)),
    "index_tip": ("index_intermediate", (-0.0008, 0.045, -0.005)),
    "middle_tip": ("middle_intermediate", (-0.001, 0.048, -0.005)),
    "ring_tip": ("ring_intermediate", (-0.0008, 0.045, -0.005)),
    "pinky_tip": ("pinky_intermediate", (-0.0008, 0.037, -0.005)),
}

# Capsules: (start, end-or-tip, radius, end_is_tip) in the link frame. The link
# centre line is offset along the joint axis (z) like the URDF meshes.
CAPSULES: Final = {
    "thumb_proximal": ((0.012, 0.0094, -0.008), (0.04407, 0.034553, -0.008), 0.0095, False),
    "thumb_intermediate": ((0.0, 0.0, -0.0072), (0.020248, 0.010156, -0.0072), 0.0085, False),
    "thumb_distal": ((0.0, 0.0, -0.006), (0.0202, 0.0140, -0.006), 0.0075, True),
    "index_proximal": ((0.0, 0.0, -0.006), (-0.0026138, 0.032026, -0.006), 0.0075, False),
    "index_intermediate": ((0.0, 0.0, -0.005), (-0.0008, 0.045, -0.005), 0.007, True),
    "middle_proximal": ((0.0, 0.0, -0.006), (-0.0024229, 0.032041, -0.006), 0.0075, False),
    "middle_intermediate": ((0.0, 0.0, -0.005), (-0.001, 0.048, -0.005), 0.007, True),
    "ring_proximal": ((0.0, 0.0, -0.006), (-0.0024229, 0.032041, -0.006), 0.0075, False),
    "ring_intermediate": ((0.0, 0.0, -0.005), (-0.0008, 0.045, -0.005), 0.007, True),
    "pinky_proximal": ((0.0, 0.0, -0.006), (-0.0024229, 0.032041, -0.006), 0.0075, False),
    "pinky_intermediate": ((0.0, 0.0, -0.005), (-0.0008, 0.037, -0.005), 0.007, True),
}

#: Palm box (hand frame): the URDF's palm boxes (x from -22.8 to +16.4 mm, z +-40.7 mm)
#: extended to the wrist flange (y from -128.4 to -5 mm). The URDF's flange cylinder
#: (radius 28 mm) would stand 5 mm proud of the palm face, so that a palm pressed
#: on a flat face would touch it only along the flange edge and pivot; here the
#: palm face is flat from the wrist to the finger roots.
PALM_BOX_POS: Final = (-0.0032, -0.0667, 0.0)
PALM_BOX_HALF: Final = (0.0196, 0.0617, 0.0407)
HUB_SIZE: Final = 0.006  # thumb yaw hub sphere radius (no contact)

MASS: Final = {
    "palm": 0.39,
    "thumb_proximal_base": 0.004,
    "thumb_proximal": 0.010,
    "thumb_intermediate": 0.006,
    "thumb_distal": 0.005,
    **{f"{f}_proximal": 0.012 for f in ("index", "middle", "ring", "pinky")},
    **{f"{f}_intermediate": 0.010 for f in ("index", "middle", "ring", "pinky")},
}

#: Same-hand body pairs that overlap by construction and must not collide.
EXCLUDES: Final = (
    ("palm", "thumb_proximal"),
    ("palm", "thumb_intermediate"),
)

FINGERS: Final = ("index", "middle", "ring", "pinky")

#: Same-hand body pairs that no joint values bring into contact: (body, body, smallest distance in m over
#: the joints' ranges, see ``models.robot.self_collision``). Excluded when ``HandConfig.prune_pairs``.
NEVER_TOUCH: Final = (
    ("thumb_proximal", "thumb_distal", 0.0057),
    *((f"{a}_{la}", f"{b}_{lb}", 0.0033)
      for i, a in enumerate(FINGERS) for b in FINGERS[i + 1:]
      for la in ("proximal", "intermediate") for lb in ("proximal", "intermediate")),
)

#: palm_center site frame in the hand frame: z = palm normal (-x), x = fingers (-y), y = +z.
PALM_SITE_QUAT: Final = (0.5, 0.5, -0.5, -0.5)
