name: trashcan
description: round plastic trash can (collision and SDF as a closed cylinder)
frame: base_center
mass: 1.0
friction: 0.5
inertia: shell
rgba: [0.35, 0.38, 0.4, 1.0]
primitives:
  - {kind: cylinder, size: [0.15, 0.18], pos: [0, 0, 0.18], label: body}
source:
  dimensions: estimate from OMOMO renders (a waist-low round bin); 0.30 m diameter, 0.36 m tall
  mass: estimate (empty plastic bin of this size ~0.8-1.2 kg)
  friction: estimate for smooth plastic against rubber/skin
