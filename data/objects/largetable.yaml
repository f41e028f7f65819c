name: largetable
description: rectangular four-legged table
frame: base_center
mass: 12.0
friction: 0.6
inertia: solid
rgba: [0.92, 0.92, 0.9, 1.0]
primitives:
  - {kind: box, size: [0.50, 0.30, 0.015], pos: [0, 0, 0.725], label: top}
  # legs reach 5 mm into the top (no coplanar faces)
  - {kind: box, size: [0.02, 0.02, 0.3575], pos: [0.46, 0.26, 0.3575], label: leg}
  - {kind: box, size: [0.02, 0.02, 0.3575], pos: [-0.46, 0.26, 0.3575], label: leg}
  - {kind: box, size: [0.02, 0.02, 0.3575], pos: [0.46, -0.26, 0.3575], label: leg}
  - {kind: box, size: [0.02, 0.02, 0.3575], pos: [-0.46, -0.26, 0.3575], label: leg}
source:
  dimensions: estimate from OMOMO renders (a white rectangular table two people-widths long); top 1.00 x 0.60 x 0.03 m, height 0.74 m, 4 cm square legs
  mass: estimate (particle-board top and legs of this size, ~10-15 kg)
  friction: estimate for laminated wood against rubber/skin (0.5-0.7)
