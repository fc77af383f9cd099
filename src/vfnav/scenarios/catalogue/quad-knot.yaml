# Rezende (2022), Section 5.2.1, Figures 5.1 and 5.2: a quadcopter (model (4.1)) follows the
# "knot" curve (5.2) with the thrust and body-rate controller of Chapter 4. No disturbance.
name: quad-knot
title: Quadcopter following the knot curve
thesis: "5.2.1, Fig. 5.1-5.2"
description: >
  The quadcopter model (4.1) with m = 0.5 kg and linear drag k_d = 0.05 N s/m follows the knot
  (5.2) with G = (2/pi) atan(k_f D). Expected (Fig. 5.2): beta converges first, then
  ||Phi - v||, then D goes to zero (D may grow at the start).
curve:
  type: named
  name: knot               # r(s) = [sin s + 2 sin 2s, cos s - 2 cos 2s, -sin 3s] (5.2)
robot:
  type: quadcopter
  mass: 0.5
  g: 9.81
  drag: 0.05               # f_d = -k_d v
field:
  speed: 4.0               # v_r
  gain: {type: atan, k_f: 1.0}
controller:
  type: quadcopter
  k_v: 2.0
  k_beta: 5.0
  # Not given in the thesis. The heading follows the field: with a fixed heading the yaw rate
  # spikes to about 25 rad/s where the drone tilts near 90 degrees (the thrust axis then lies
  # almost along the fixed heading, and the reference x axis turns fast); along the field it
  # stays under 5 rad/s.
  heading: field
initial:
  position: [3.0, 3.0, 1.0]   # not given in the thesis: a start off the curve, at rest, level
  velocity: [0.0, 0.0, 0.0]
time:
  duration: 25.0           # not given in the thesis: about five laps of the knot
  control_rate: 100        # Hz
  substeps: 2
convergence:
  distance: 0.05           # D below 5 cm counts as converged
  settle: 1.0            # the max after convergence is taken from 1 s after D first got there
  transient: 15.0        # the residual is measured over the last 10 s (two laps)
checks:
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: 0.05
    note: D stays within 5 cm once it got there (asymptotic convergence, no disturbance)
  - metric: distance_max_after_transient
    max: 0.015
    min_duration: 20
    note: >
      D keeps a periodic residual: its largest value over the last 10 s is 0.91 cm at 100 Hz,
      0.46 cm at 200 Hz and 0.23 cm at 400 Hz, proportional to the control period. It is the
      floor of the zero-order hold (the continuous-time law of Chapter 4 applied with commands
      held for one period), not a steady error of the law; the limit leaves 1.6x margin at
      100 Hz.
outputs:
  figures: [snapshots, quad_errors, distance, velocity]
  snapshots: [1.0, 3.0, 8.0, 25.0]
