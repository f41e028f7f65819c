name: floorlamp
description: floor lamp with a heavy disc base, a thin pole and a drum shade
frame: base_center
mass: 3.8
friction: 0.5
inertia: solid
rgba: [0.85, 0.82, 0.75, 1.0]
primitives:
  # density_scale splits the mass: base ~2.6 kg, pole ~0.7 kg, shade ~0.5 kg
  - {kind: cylinder, size: [0.14, 0.015], pos: [0, 0, 0.015], density_scale: 1.0, label: base}
  - {kind: cylinder, fromto: [0, 0, 0.025, 0, 0, 1.40], size: [0.012], density_scale: 0.8, label: pole}
  - {kind: cylinder, size: [0.18, 0.13], pos: [0, 0, 1.50], density_scale: 0.0134, label: shade}
source:
  dimensions: estimate from OMOMO renders (a standing lamp about as tall as a person's shoulder); 1.63 m tall, base 0.28 m, shade 0.36 m wide
  mass: estimate (steel base ~2.6 kg, pole ~0.7 kg, shade ~0.5 kg)
  friction: estimate for painted metal against rubber/skin
