# The Weave DAG. Each stage is a module honouring pipeline.stage's contract;
# `weave run` executes them in dependency order, reusing every artifact whose
# content key (code + params + inputs) already exists.
store:
  root: artifacts          # relative to this file; WEAVE_ARTIFACTS overrides; fsspec URLs work

default_profile: smoke

stages:
  load:
    module: stages.load
    kind: per_unit
    description: typed, validated HOI clips (human joints, object pose, contact labels)
    params:
      # the two real OMOMO clips plus 2 synthetic clips per library object (1 train, 1 test);
      # or a folder of clips: InterMimic .pt and/or SMPL-X .npz (+ sidecar)
      source: [bundled, synthetic]
      synthetic_per_object: 2
      fps: 30.0

  retarget:
    module: stages.retarget
    kind: per_unit
    inputs: [load]
    description: contact-aware whole-body IK onto the G1 (mink + DAQP)
    params:
      scaling: ground_contact   # or height_table (GMR per-segment scaling by subject height)
      object_reach: adapt       # or preserve

profiles:
  smoke: {}                # CPU, a few minutes: what `make run` uses
  full: {}                 # GPU machine, full training budgets
