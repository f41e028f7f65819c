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

  refine_hands:
    module: stages.refine_hands
    kind: per_unit
    inputs: [retarget, load]
    description: contact-aware arm + finger refinement with force closure (casadi/IPOPT) and a physics hold check
    params:
      hold_frames: 20

  approach:
    module: stages.approach
    kind: per_unit
    inputs: [refine_hands]
    description: walk-up prefix (placo LIPM + whole-body IK) per clip x K start azimuths (3 train, 5 test)
    params:
      source_stage: refine_hands
      backend: lipm
      test_clips: &test_clips [sub10_largebox_049, "synth_*_001"]   # split by captured sequence
      # 0.5 s finds no calm double-support seam in sub10_largebox_049 (its first
      # 13 frames have the feet 0.52-0.56 m apart, the pelvis moving 0.3-0.7 m/s); the first
      # calm normal-width stance is at 0.77 s
      seam_window_s: 1.0

  annotate:
    module: stages.annotate
    kind: per_unit
    inputs: [approach]
    description: 50 Hz references with body poses, velocities and per-link contact labels {-1,0,1}
    params:
      fps: 50.0
      delta_contact_m: 0.02
      delta_far_m: 0.10
      test_clips: *test_clips

  feasible:
    module: stages.feasible
    kind: per_unit
    inputs: [annotate]
    description: physics-based retargeting on the CPU (receding-horizon MPPI), judged by replay in the tracking environment
    params:
      select: ["*"]          # globs of annotate units; the profiles below narrow it
      samples: 64
      iterations: 2
      horizon_knots: 8
      threads: 2

  reference_library:
    module: stages.reference_library
    kind: dataset
    inputs: [annotate]
    description: index of all references by split; per-object counts and hours

  train:
    module: stages.train
    kind: dataset
    inputs: [annotate, feasible]
    description: one PPO tracking policy over all train references and objects (SimBaV2, Muon + AdamW)
    params:
      worlds: 4096
      backend: warp
      iterations: 100000
      steps_per_env: 24
      epochs: 5
      minibatches: 4
      network: simbav2
      optimizer: muon
      actor_hidden: 512      # the paper's sizes; the smoke profile shrinks them for a CPU
      actor_blocks: 1
      critic_hidden: 1024
      critic_blocks: 2
      checkpoint_every: 500

  evaluate:
    module: stages.evaluate
    kind: dataset
    inputs: [train, annotate]
    description: success, progress and tracking errors of the trained and the untrained policy, per split and object

  export:
    module: stages.export
    kind: dataset
    inputs: [train, annotate, feasible]
    description: executed rollouts of the trained policy with contact annotations (Zarr + Parquet + LeRobot layout)
    params:
      rollouts_per_reference: 1
      randomize: true
      keep: success          # physically consistent data only

profiles:
  smoke:                   # CPU, a few minutes: what `make run` uses
    # planning takes ~30 s per second of motion on 2 cores (~11 min for one 21.6 s walk-up), more than
    # make run's budget: the smoke run plans nothing; `--profile cpu` or `--set feasible.select=[UNIT]` plans
    feasible: {select: []}
    # the interaction at half its captured speed: a person lifts the box ~1 m/s, faster than the G1's
    # arms (PD gains as in training) carry it by squeeze; the walk-up keeps its own timing (docs/stages.md)
    annotate: &cpu_tempo {interaction_tempo: 0.5}
    train: &cpu_train {backend: cpu, worlds: 64, iterations: 30, actor_hidden: 256, critic_hidden: 256,
                       critic_blocks: 1, checkpoint_every: 10}
    export: {keep: all}    # a few-minute policy rarely finishes a reference: keep every episode
  cpu:                     # CPU, every reference planned (hours); training as in smoke
    annotate: *cpu_tempo
    train: *cpu_train
    export: {keep: all}
  full:                    # GPU machine (mujoco_warp), the paper's sizes, 100k iterations; no CPU planning
    feasible: {select: []}
