name: clothesstand
description: coat stand, a pole on four splayed feet with four hooks at the top
frame: base_center
mass: 3.0
friction: 0.6
inertia: solid
rgba: [0.45, 0.3, 0.18, 1.0]
primitives:
  - {kind: cylinder, fromto: [0, 0, 0.04, 0, 0, 1.74], size: [0.018], label: pole}
  - {kind: capsule, fromto: [0, 0, 0.10, 0.28, 0, 0.02], size: [0.02], label: foot}
  - {kind: capsule, fromto: [0, 0, 0.10, -0.28, 0, 0.02], size: [0.02], label: foot}
  - {kind: capsule, fromto: [0, 0, 0.10, 0, 0.28, 0.02], size: [0.02], label: foot}
  - {kind: capsule, fromto: [0, 0, 0.10, 0, -0.28, 0.02], size: [0.02], label: foot}
  - {kind: capsule, fromto: [0, 0, 1.60, 0.12, 0, 1.68], size: [0.012], label: hook}
  - {kind: capsule, fromto: [0, 0, 1.60, -0.12, 0, 1.68], size: [0.012], label: hook}
  - {kind: capsule, fromto: [0, 0, 1.60, 0, 0.12, 1.68], size: [0.012], label: hook}
  - {kind: capsule, fromto: [0, 0, 1.60, 0, -0.12, 1.68], size: [0.012], label: hook}
  - {kind: sphere, size: [0.03], pos: [0, 0, 1.75], label: finial}
source:
  dimensions: estimate from OMOMO renders (a wooden coat stand taller than the subjects' heads); 1.78 m tall, feet span 0.60 m, pole 3.6 cm thick
  mass: estimate (wooden coat stands of this size weigh 2.5-4 kg)
  friction: estimate for varnished wood against rubber/skin
