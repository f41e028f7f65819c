# SMPL-H (OMOMO / InterMimic, 52 joints) -> Unitree G1 29-DoF + Inspire hands.
#
# The retargeting IK (retarget) reads everything robot- and source-specific from
# this table: which robot frame follows which human joint, with which weights
# in each of the two passes per frame, the robot pose that matches the SMPL-H
# rest pose, scale factors, foot and hand definitions, regularisation, velocity
# limits and collision margins. Units: metres, radians, seconds; weights are
# dimensionless costs on errors in m (positions) and rad (orientations).
#
# Frames. World z up. At the SMPL-H rest pose every OMOMO body quaternion is the
# identity and the body is a T-pose facing +x, left along +y, palms down (checked
# on the bundled clips: bone offsets in the parent frames are constant and point
# along +z for the spine, +-y for the arms, +x for the feet). The orientation
# target of a robot frame is therefore  q_human(t) * q_robot_frame(tpose), where
# q_robot_frame(tpose) is the frame's world orientation with the pelvis at the
# identity and the joints at `tpose` below.
schema: weave.ik.table/1
source: smplh_52
robot: g1_29dof_inspire
robot_height_m: 1.32
# Optional: `pelvis_cap: {height_m: <m>, delay_s: <s>, ramp_s: <s>}` (retarget.height_cap), the highest
# pelvis (m above the floor) the IK may use; the G1's straight legs stand it at ~0.79 m, so above that the
# stance soles float. The first frame (the walk-up's seam) is solved without it; the bound stays at that
# frame's pelvis height for `delay_s`, then comes down to `height_m` over `ramp_s`. Off: with
# {0.775, 0.3, 1.0} the walk-ups pass, but refine's hold rate fell on two of four clips measured
# (docs/stages.md, "retarget").

# Static balance while both feet are in stance (retarget.balance): the robot's centre of mass stays over
# the rectangle the two soles span, `margin` inside it. The sole's extent in its ankle-roll link frame
# (m): the simulation's four contact spheres (radius 0.01) sit at x = -0.05 and 0.125, y = +-0.022.
balance: {heel_x: -0.06, toe_x: 0.135, half_width: 0.032, margin: 0.03}

# Robot joint angles (rad) that reproduce the SMPL-H rest pose: arms out and
# ~17 deg below horizontal (the SMPL-H template's upper-arm slope), elbows
# straight, palms down. Joints not listed are 0.
tpose:
  left_shoulder_roll_joint: 1.27
  right_shoulder_roll_joint: -1.27
  left_elbow_joint: 1.5708
  right_elbow_joint: 1.5708

# Virtual sites added to the IK model (body frame offsets in m).
sites:
  left_toe: {body: left_ankle_roll_link, pos: [0.10, 0.0, -0.02]}
  right_toe: {body: right_ankle_roll_link, pos: [0.10, 0.0, -0.02]}
  # sole centre: on the plane of the foot capsules' lowest points (0.035 m below the ankle roll axis)
  left_sole: {body: left_ankle_roll_link, pos: [0.04, 0.0, -0.035]}
  right_sole: {body: right_ankle_roll_link, pos: [0.04, 0.0, -0.035]}

# Per-segment scales for `scaling: height_table` (GMR style): robot segment
# length / human segment length for a human of `reference_height_m`; a subject
# of height h gets scale * reference_height_m / h. Measured on the two bundled
# clips (legs hip->ankle, arms shoulder->wrist, spine pelvis->shoulder, root:
# standing pelvis height); both subjects agree within 2%.
height_table:
  reference_height_m: 1.75
  scale: {root: 0.84, legs: 0.80, spine: 0.56, arms: 0.70}

# Matched frames. `rot`/`pos`: weights in pass 1 (orientation first) and pass 2
# (position refinement). `pos` is a RELATIVE position target: the vector from
# the `anchor` frame to this frame follows the scaled human vector between the
# two matched joints (the root's `pos` is its WORLD x, y; its height is free).
frames:
  - {robot: pelvis, type: body, human: Pelvis, segment: root, rot: [10.0, 5.0], pos: [20.0, 20.0]}
  - {robot: left_hip_roll_link, type: body, human: L_Hip, segment: legs, rot: [2.0, 1.0], pos: [0.0, 0.0], anchor: pelvis}
  - {robot: right_hip_roll_link, type: body, human: R_Hip, segment: legs, rot: [2.0, 1.0], pos: [0.0, 0.0], anchor: pelvis}
  - {robot: left_knee_link, type: body, human: L_Knee, segment: legs, rot: [5.0, 3.0], pos: [0.0, 1.0], anchor: left_hip_roll_link}
  - {robot: right_knee_link, type: body, human: R_Knee, segment: legs, rot: [5.0, 3.0], pos: [0.0, 1.0], anchor: right_hip_roll_link}
  - {robot: left_ankle_roll_link, type: body, human: L_Ankle, segment: legs, rot: [3.0, 2.0], pos: [0.0, 0.0], anchor: left_knee_link}
  - {robot: right_ankle_roll_link, type: body, human: R_Ankle, segment: legs, rot: [3.0, 2.0], pos: [0.0, 0.0], anchor: right_knee_link}
  - {robot: left_toe, type: site, human: L_Toe, segment: legs, rot: [0.0, 0.0], pos: [0.0, 2.0], anchor: left_hip_roll_link}
  - {robot: right_toe, type: site, human: R_Toe, segment: legs, rot: [0.0, 0.0], pos: [0.0, 2.0], anchor: right_hip_roll_link}
  - {robot: torso_link, type: body, human: Chest, segment: spine, rot: [10.0, 5.0], pos: [0.0, 0.0], anchor: pelvis}
  - {robot: left_shoulder_yaw_link, type: body, human: L_Shoulder, segment: arms, rot: [5.0, 2.0], pos: [0.0, 0.0], anchor: torso_link}
  - {robot: right_shoulder_yaw_link, type: body, human: R_Shoulder, segment: arms, rot: [5.0, 2.0], pos: [0.0, 0.0], anchor: torso_link}
  - {robot: left_elbow_link, type: body, human: L_Elbow, segment: arms, rot: [5.0, 2.0], pos: [0.0, 1.0], anchor: left_shoulder_yaw_link}
  - {robot: right_elbow_link, type: body, human: R_Elbow, segment: arms, rot: [5.0, 2.0], pos: [0.0, 1.0], anchor: right_shoulder_yaw_link}
  - {robot: left_wrist_yaw_link, type: body, human: L_Wrist, segment: arms, rot: [3.0, 2.0], pos: [0.0, 3.0], anchor: left_shoulder_yaw_link}
  - {robot: right_wrist_yaw_link, type: body, human: R_Wrist, segment: arms, rot: [3.0, 2.0], pos: [0.0, 3.0], anchor: right_shoulder_yaw_link}

# Feet: stance from the human toe (hysteresis thresholds in the retarget config),
# foot sticking as a soft world target on the sole (x, y locked at stance
# onset, z on the floor) and a flat foot with the yaw locked at onset.
feet:
  left: {link: left_ankle_roll_link, sole: left_sole, toe: left_toe, human_toe: L_Toe, human_ankle: L_Ankle}
  right: {link: right_ankle_roll_link, sole: right_sole, toe: right_toe, human_toe: R_Toe, human_ankle: R_Ankle}
foot_weights: {stance_pos: 60.0, stance_rot: 8.0}

# Hands: the human palm point is the mean of the listed joints; a hand is in
# contact in a frame where any joint in `contact` (a range, inclusive) has label 1.
# `palm_normal` is the palm's outward normal in the palm site frame.
hands:
  left:
    palm_site: left_hand_palm_center
    human_palm: [L_Wrist, L_Index1, L_Middle1, L_Ring1, L_Pinky1]
    contact: [L_Wrist, L_Thumb3]
    palm_normal: [0.0, 0.0, 1.0]
  right:
    palm_site: right_hand_palm_center
    human_palm: [R_Wrist, R_Index1, R_Middle1, R_Ring1, R_Pinky1]
    contact: [R_Wrist, R_Thumb3]
    palm_normal: [0.0, 0.0, 1.0]
hand_weights: {contact_pos: 40.0, contact_normal: 3.0}

# Regularisation (weights per DoF): damping on the step (damping), pull towards
# the constant-velocity prediction (acceleration), pull towards the previous
# frame's solution on the floating base and the legs from the third frame on
# (velocity), weak posture towards `tpose`-free neutral (all zeros except the
# home leg bend). The acceleration term alone is an underdamped filter:
# e_t = c (2 e_{t-1} - e_{t-2}) has complex roots of modulus sqrt(c) for any
# c < 1, so the pelvis rings at ~3 Hz (6 cm in synth_largebox_000's crouch,
# where the person stays within 1 cm). velocity 2.0 damps it, but it is OFF: on
# all DoFs it made the palms lag their contact targets (that clip's refine hold
# rate 0.90 -> 0.05-0.20); on the base and legs only, the seam frames of
# sub10_largebox_049 changed enough that all 5 of its walk-ups failed the ZMP
# gate (zmp_inside_frac 0.997-0.999; docs/stages.md, retarget).
regularization: {damping: 1.0, acceleration: 2.0, velocity: 0.0, posture: 0.1}

# Joint speed limits (rad/s) by joint-name prefix match; root limits in m/s and rad/s.
velocity_limits:
  hip: 20.0
  knee: 20.0
  ankle: 20.0
  waist: 15.0
  shoulder: 20.0
  elbow: 20.0
  wrist: 20.0
  root_linear: 4.0
  root_angular: 12.0

# Soft non-penetration (every robot collision geom vs floor, object and the robot itself,
# for the pairs the simulation collides):
# linearised distance constraints with a non-negative slack each, penalised in
# the cost, so the QP is always feasible. Distances in m.
collision:
  detect: 0.06          # body-vs-object pairs closer than this get a constraint row
  detect_hand: 0.03     # hand-vs-object/floor pairs (hands sit at the object most of the time)
  detect_floor: 0.03    # body-vs-floor pairs
  detect_self: 0.03     # robot-vs-robot pairs
  body_object: 0.010    # minimum distance, G1 body capsules vs object
  body_floor: 0.0       # G1 body (incl. feet) vs floor
  hand_object: -0.015   # hand geoms may press into the object: the neutral open thumb stands 2.5 cm
                        # proud of the palm surface, so a flat palm needs it (refine_hands moves it)
  hand_floor: 0.0
  self_min: 0.0         # robot vs robot (e.g. a wrist capsule vs a thigh)
  gain: 0.8             # fraction of the distance to the margin closable per iteration
  slack_quadratic: 1.0e5
  slack_linear: 1.0e3
