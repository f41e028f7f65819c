# OMOMO "largebox": a cardboard box. The object frame is the MESH frame, because
# the OMOMO clips give the pose of that frame; the box is rotated inside it.
name: largebox
description: OMOMO large cardboard box (real scanned mesh from the holosoma-retargeting wheel)
frame: mesh
mass: 2.0
friction: 0.9
inertia: shell            # cardboard: the mass sits in the walls
rgba: [0.76, 0.6, 0.42, 1.0]
mesh:
  holosoma: models/largebox/largebox.obj
  fit: box                # minimum-volume oriented bounding box (~0.335 x 0.338 x 0.360 m)
  sdf: primitives         # the scan is not watertight: signed distance uses the fitted box
  up: "-z"                # in the OMOMO clips the mesh z axis points down whenever the box rests
source:
  dimensions: >-
    fitted to the OMOMO mesh shipped in holosoma-retargeting 0.1.0
    (models/largebox/largebox.obj, metres); oriented bounding box 0.335 x 0.338 x 0.360 m.
    The scanned faces bulge: the median face point is 0.7-2.4 cm inside the box faces.
  mass: >-
    estimate: OMOMO publishes no object masses and holosoma's largebox.xml uses a 0.1 kg
    placeholder; 2.0 kg assumes a lightly filled double-wall cardboard box
    (an empty one of this size is ~0.4-0.6 kg).
  friction: holosoma's largebox.xml (friction="0.9 0.5 0.5"); sliding coefficient only.
