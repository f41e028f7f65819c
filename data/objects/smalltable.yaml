name: smalltable
description: square side table with a thick top
frame: base_center
mass: 3.5
friction: 0.6
inertia: solid
rgba: [0.95, 0.95, 0.95, 1.0]
primitives:
  - {kind: box, size: [0.25, 0.25, 0.025], pos: [0, 0, 0.425], label: top}
  - {kind: box, size: [0.025, 0.025, 0.2025], pos: [0.225, 0.225, 0.2025], label: leg}
  - {kind: box, size: [0.025, 0.025, 0.2025], pos: [-0.225, 0.225, 0.2025], label: leg}
  - {kind: box, size: [0.025, 0.025, 0.2025], pos: [0.225, -0.225, 0.2025], label: leg}
  - {kind: box, size: [0.025, 0.025, 0.2025], pos: [-0.225, -0.225, 0.2025], label: leg}
source:
  dimensions: estimate from OMOMO renders (a small square side table); top 0.50 x 0.50 x 0.05 m, height 0.45 m, 5 cm square legs
  mass: estimate (hollow-core flat-pack side table of this size weighs ~3-4 kg)
  friction: estimate for lacquered board against rubber/skin
