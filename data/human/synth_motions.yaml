# Motion and grasp rules of the synthetic human-object interaction generator (motion.synth).
#
# Each library object has a TYPE; a type names a grasp rule (computed from the object's
# geometry by motion.synth.grasp) and its parameters, how the subject approaches, how
# high the object is lifted and where the subject stands. Ranges [lo, hi] are sampled
# uniformly per clip from the seed. Lengths in metres unless marked "H" (fraction of the
# subject's stature); angles in degrees; durations in seconds.
#
# Grasp rules (both hands: the LEFT hand takes the region on the subject's left):
#   side_faces  - the two faces of the object's upright bounding box perpendicular to the
#                 subject's left-right axis; palm centre at `height` x object height and
#                 `along` x half depth along the facing direction (negative: near side).
#   edge_faces  - the same on the outer edge faces of the part labelled `part` (table tops):
#                 palm centre at the part's mid-thickness.
#   part_faces  - one named face per hand: `regions` lists (part label, face axis in the
#                 object frame, height and along fractions of that part); the subject stands
#                 beside the object so that the two face normals point to its left and right.
#   pole        - the vertical part `part`, gripped from its left and right sides at two
#                 heights (`heights`, H) with the proximal palm crease (power grasp).
# Approach (the subject's facing direction in the object's upright frame):
#   faces       - along one of the four horizontal face normals (seeded)
#   long_side   - along one of the two normals of the long sides
#   sides       - along +y or -y (the object's side: the chair faces +x)
#   any         - any azimuth (round objects)

objects:
  largebox: box
  smallbox: box
  plasticbox: crate
  trashcan: round
  largetable: large_table
  smalltable: small_table
  woodchair: chair
  floorlamp: pole
  clothesstand: stand

types:
  box:
    grasp: {rule: side_faces, height: [0.45, 0.65], along: [-0.15, 0.10]}
    approach: faces
    palm: center
    roll_free: true            # the hand may turn about the palm normal while reaching
    finger_pitch: [-35, -15]   # preferred finger direction: forward, tilted down
    stand_gap: [0.0, 0.015]    # H: extra distance beyond the nearest stance whose feet, legs and trunk clear
                               # the object in the crouch the grasp needs (searched on the object's SDF)
    stance_width: [0.17, 0.22] # H: ankle to ankle while grasping (wide: a low box fits between the feet)
    lift: {hands_to: [0.53, 0.58]}   # H: mean hand height while carried
    carry_gap: [0.10, 0.12]    # H: the body axis to the object's nearest point while carried
  crate:
    grasp: {rule: side_faces, height: [0.70, 0.82], along: [-0.10, 0.10]}
    approach: faces
    palm: center
    roll_free: true
    finger_pitch: [-35, -15]
    stand_gap: [0.0, 0.015]
    stance_width: [0.16, 0.20]
    lift: {hands_to: [0.53, 0.58]}
    carry_gap: [0.10, 0.12]
  round:
    grasp: {rule: side_faces, height: [0.55, 0.75], along: [-0.10, 0.05]}
    approach: any
    palm: center
    roll_free: true
    finger_pitch: [-35, -15]
    stand_gap: [0.0, 0.015]
    stance_width: [0.16, 0.20]
    lift: {hands_to: [0.53, 0.58]}
    carry_gap: [0.10, 0.12]
  large_table:
    grasp: {rule: edge_faces, part: top, along: [-0.65, -0.50]}
    approach: long_side
    palm: center
    roll_free: true
    finger_pitch: [-10, 0]
    stand_gap: [0.0, 0.015]
    stance_width: [0.12, 0.16]
    lift: {hands_to: [0.47, 0.52]}
    carry_gap: [0.10, 0.12]
  small_table:
    grasp: {rule: edge_faces, part: top, along: [-0.30, -0.10]}
    approach: faces
    palm: center
    roll_free: true
    finger_pitch: [-10, 0]
    stand_gap: [0.0, 0.015]
    stance_width: [0.12, 0.16]
    lift: {hands_to: [0.44, 0.50]}
    carry_gap: [0.10, 0.12]
  chair:
    grasp:
      rule: part_faces
      regions:
        - {part: back rest, face: -x, height: [0.2, 0.6], along: [-0.6, -0.4]}
        - {part: seat, face: +x, height: [0.0, 0.0], along: [-0.6, -0.4]}
    approach: sides
    palm: center
    roll_free: true
    finger_pitch: [-30, -10]
    stand_gap: [0.0, 0.015]
    stance_width: [0.12, 0.16]
    lift: {hands_to: [0.46, 0.52]}
    carry_gap: [0.10, 0.12]
  pole:
    grasp: {rule: pole, part: pole, heights: [[0.47, 0.52], [0.60, 0.66]]}
    approach: any
    palm: distal
    roll_free: false
    finger_pitch: [0, 0]
    stand_gap: [0.0, 0.015]
    stance_width: [0.12, 0.16]
    lift: {by: [0.30, 0.36]}   # the base clears the shins and feet of the walking subject
    carry_gap: [0.11, 0.13]
    step_length: [0.13, 0.16]  # careful short steps
  stand:                       # the coat stand: approached between two of its feet
    grasp: {rule: pole, part: pole, heights: [[0.47, 0.52], [0.60, 0.66]]}
    approach: diagonals
    palm: distal
    roll_free: false
    finger_pitch: [0, 0]
    stand_gap: [0.0, 0.015]
    stance_width: [0.12, 0.16]
    lift: {by: [0.34, 0.40]}
    carry_gap: [0.11, 0.13]
    step_length: [0.13, 0.16]

# Phase durations (s), sampled per clip.
timing:
  stand: [0.3, 0.5]        # standing still, facing the object
  reach: [1.5, 1.9]        # bend (a deep squat for an object on the floor) and bring the hands to the grasp regions
  grip: [0.2, 0.3]         # fingers close on the surface (hands in contact)
  lift: [1.3, 1.6]         # a steady lift: the hands hold the object only by squeeze and friction
  place: [1.2, 1.5]
  release: [0.25, 0.4]     # fingers open, palms back off the surface
  retreat: [0.45, 0.65]    # arms back down and stand up, then the step back
  end: [0.2, 0.4]
  pregrasp_frac: 0.7       # fraction of the reach spent reaching the pre-grasp pose
  pregrasp_gap: 0.06       # palm distance from the surface at the pre-grasp pose (m)
  reach_bulge: 0.06        # the reach path bows out this far along the surface normal (m)
  retreat_gap: 0.08        # palm distance from the surface after the release (m)
  max_duration: 10.0       # s: the carry is shortened (fewer steps) to keep clips this long where it can
  min_carry: 1.0           # m: ... but never below this (at the careful carry pace every default clip
                           # carries 1.0 m and lasts 11-13 s)
  floor_clearance: 0.24    # m: lowest point of a carried object above the floor (clears feet and shins)

# Carry: a flat-footed walking gait along a straight line; a careful walk with a bulky object held
# out front (0.4-0.5 m/s for a 1.75 m subject; the robot's own walk-up walks at 0.35 m/s).
carry:
  distance: [1.0, 3.0]     # object travel (m)
  turn: [-50, 50]          # walking direction relative to the facing (deg)
  step_length: [0.14, 0.17] # H
  single_support: [0.45, 0.55]
  double_support: [0.12, 0.16]
  clearance: [0.05, 0.07]  # swing foot lift (m)
  stance_width: 0.10       # H: distance between the ankles while walking
  sway: 0.45               # fraction of the way the pelvis shifts toward the stance foot
  step_back: [0.18, 0.25]  # m: the two steps back after the release
  object_yaw: [-30, 30]    # world yaw of the object at the start (deg; added to the approach choice)
  height_m: [1.60, 1.90]   # subject stature when not given (m)

# Keyframe postures (hinge angles in degrees, the same value on both sides: the right side's
# hinge axes are mirrored). The IK's posture target and its pelvis and chest targets blend
# linearly from `stand` (c = 0) to `crouch` (c = 1); the pelvis target is placed so that the
# blended posture's ankles sit on the planned footholds (consistent targets). Sagittal angles
# sum to zero along each leg (pelvis tilt + hip + knee + ankle) so the feet stay flat.
posture:
  stand:
    pelvis_pitch: 0
    joints: {"Hip:y": -3, "Knee:y": 6, "Ankle:y": -3, "Shoulder:x": -75, "Elbow:z": -15}
  crouch:            # a deep squat with the back bent forward, arms reaching forward-down
    pelvis_pitch: 30
    joints: {"Hip:y": -115, "Knee:y": 110, "Ankle:y": -25, "Torso:y": 20, "Spine:y": 20, "Chest:y": 15,
             "Neck:y": -25, "Head:y": -10, "Shoulder:x": -80, "Shoulder:z": -45, "Elbow:z": -20}
  # crouch just enough that both grasp points are within reach_frac of the arm's length
  # (shoulder to palm centre) from the shoulders
  reach_frac: 0.88
  carry_reach_frac: 0.97  # while carrying, nearly straight arms are fine (a big box held out front)
  clearance: 0.02       # m: skin of the legs and trunk to the object when choosing the stance
