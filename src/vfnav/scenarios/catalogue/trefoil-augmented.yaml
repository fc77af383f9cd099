# Rezende (2022), Section 5.3.1.2, Figures 5.19-5.22: the augmented field (3.53) with the
# virtual parameter law (3.56) follows the self-intersecting trefoil (5.8).
name: trefoil-augmented
title: Augmented field on the self-intersecting trefoil
thesis: "5.3.1.2, Fig. 5.19-5.22"
description: >
  The trefoil crosses itself three times at the origin. With the virtual parameter s_v the
  robot ignores the crossings: the global distance D drops to zero there while D_v does not.
  Started with s_v(0) = s* (3.54), D_v = D from the start; started elsewhere, D_v meets D after
  about 2 s.
curve:
  type: named
  name: trefoil
robot:
  type: single_integrator
  dim: 2
field:
  speed: 1.0               # not given
  gain: {type: atan, k_f: 0.5}
controller:
  type: augmented
  k_s: 1.0
  s_v0: closest            # (3.54)
initial:
  position: [-3.0, -1.0]
runs:
  - label: sv-closest
    title: "s_v(0) = s* (3.54)"
  - label: sv-elsewhere
    title: "s_v(0) != s*"
    controller:
      type: augmented
      k_s: 1.0
      s_v0: 1.5            # chosen: far from the closest parameter of x(0)
time:
  duration: 25.0
  control_rate: 50
  substeps: 1
convergence:
  distance: 0.05
checks:
  - metric: dv_meets_d_time
    run: sv-closest
    max: 0.05
    note: D_v = D from the start with (3.54)
  - metric: dv_meets_d_time
    run: sv-elsewhere
    max: 4.0
    note: D_v meets D after a few seconds (about 2 s in the thesis)
  - metric: branch_switches
    equals: 0
    note: s_v never jumps to another branch at the crossings
  - metric: laps
    min: 1.0
    min_duration: 20
    note: the robot goes round the whole trefoil, through the crossings
outputs:
  figures: [snapshots, augmented]
  snapshots: [3.0, 10.0, 25.0]
