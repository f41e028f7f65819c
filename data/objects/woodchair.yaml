name: woodchair
description: wooden dining chair with a slatted back; x points to the front
frame: base_center
mass: 5.0
friction: 0.6
inertia: solid
rgba: [0.55, 0.36, 0.2, 1.0]
primitives:
  - {kind: box, size: [0.21, 0.21, 0.0125], pos: [0, 0, 0.4375], label: seat}
  - {kind: box, size: [0.0175, 0.0175, 0.2175], pos: [0.19, 0.19, 0.2175], label: front leg}
  - {kind: box, size: [0.0175, 0.0175, 0.2175], pos: [0.19, -0.19, 0.2175], label: front leg}
  - {kind: box, size: [0.0175, 0.0175, 0.44], pos: [-0.19, 0.19, 0.44], label: rear leg and back post}
  - {kind: box, size: [0.0175, 0.0175, 0.44], pos: [-0.19, -0.19, 0.44], label: rear leg and back post}
  - {kind: box, size: [0.012, 0.18, 0.06], pos: [-0.19, 0, 0.80], label: back rest}
  - {kind: box, size: [0.012, 0.18, 0.025], pos: [-0.19, 0, 0.60], label: back rail}
source:
  dimensions: estimate from OMOMO renders (a plain wooden chair); seat 0.42 x 0.42 m at 0.45 m, back to 0.88 m, 3.5 cm square legs
  mass: estimate (solid-wood dining chairs weigh 4-7 kg)
  friction: estimate for varnished wood against rubber/skin
