name: smallbox
description: small cardboard box
frame: base_center
mass: 1.0
friction: 0.9
inertia: shell
rgba: [0.8, 0.66, 0.47, 1.0]
primitives:
  - {kind: box, size: [0.13, 0.12, 0.11], pos: [0, 0, 0.11], label: box}
source:
  dimensions: estimate from OMOMO renders (a box visibly smaller than the largebox); 0.26 x 0.24 x 0.22 m
  mass: estimate (lightly filled cardboard box)
  friction: same material as the largebox (holosoma's 0.9)
