# Rezende (2022), Section 5.2.3.2, Figures 5.8-5.10: a rotating, deforming saddle (5.6).
name: quad-saddle
title: Quadcopter following a moving, deforming saddle
thesis: "5.2.3.2, Fig. 5.8-5.10"
description: >
  The curve (5.6) turns about z at w1 = 0.05 rad/s and deforms at w2 = 0.025 rad/s. The field's
  feed-forward Phi_T makes the drone (m = 2.88 kg, v_r = 2.1 m/s, k_f = 1.8, k_v = 1) follow it;
  ||Phi_T|| never exceeds v_m, the largest normal speed of the curve over the run (computed by
  the library). With the thesis' Delta_v = 1.1 m/s the tube (5.4) bounds D.
curve:
  type: named
  name: saddle             # R_z(w1 t) [c1 cos s, c2 sin s, h0 + c3 cos(w2 t) cos^2 s]
robot:
  type: quadcopter
  mass: 2.88
field:
  speed: 2.1
  gain: {type: atan, k_f: 1.8}
controller:
  type: quadcopter
  k_v: 1.0
  k_beta: 3.0              # not given
disturbances:
  # Chosen (as for the eight) so that ||Phi - v|| stays below the thesis' Delta_v = 1.1 m/s.
  - {type: random_bounded, input: force, bound: 2.3, hold: 2.0, seed: 5}
initial:
  position: [-4.8, -4.9, 4.3]
time:
  duration: 150.0
  control_rate: 100
  substeps: 2
bound:
  type: velocity_tube      # v_m from the curve itself (field.max_local_speed over the run)
  delta_v: 1.1
  v_m: field
convergence:
  distance: bound
  settle: 5.0            # the max after convergence is taken from 5 s after entering the tube
checks:
  - metric: feedforward_max
    max: v_m
    note: "||Phi_T|| never above v_m (Fig. 5.9, bottom)"
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: distance_bound
    note: D stays in the tube I(t) once inside (Fig. 5.9, top)
outputs:
  figures: [snapshots, feedforward, velocity]
  snapshots: [10.0, 50.0, 100.0, 150.0]
  tube: true
