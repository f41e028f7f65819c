name: plasticbox
description: open-top plastic storage crate (walls and bottom 1.5 cm thick)
frame: base_center
mass: 1.5
friction: 0.5
inertia: solid
rgba: [0.3, 0.55, 0.85, 1.0]
mesh_spacing: 0.005
primitives:
  - {kind: box, size: [0.25, 0.18, 0.0075], pos: [0, 0, 0.0075], label: bottom}
  # walls overlap the bottom and each other by 2 mm (no coplanar faces)
  - {kind: box, size: [0.25, 0.0075, 0.1335], pos: [0, 0.1725, 0.1465], label: long wall}
  - {kind: box, size: [0.25, 0.0075, 0.1335], pos: [0, -0.1725, 0.1465], label: long wall}
  - {kind: box, size: [0.0075, 0.167, 0.1335], pos: [0.2425, 0, 0.1465], label: short wall}
  - {kind: box, size: [0.0075, 0.167, 0.1335], pos: [-0.2425, 0, 0.1465], label: short wall}
source:
  dimensions: estimate from OMOMO renders (a plastic storage box carried with both hands); outside 0.50 x 0.36 x 0.28 m
  mass: estimate (polypropylene crates of this size weigh 1-2 kg)
  friction: estimate for smooth polypropylene against rubber/skin (0.4-0.6)
