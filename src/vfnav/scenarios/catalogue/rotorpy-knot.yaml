# Rezende (2022), Section 5.2.1, Figures 5.1-5.2, flown on an independent simulator: RotorPy's
# hummingbird (motor lag, rotor drag, its own body-rate loop) follows the knot (5.2) with
# vfnav's thrust and body-rate controller, through RotorPy's `cmd_ctbr` abstraction. RotorPy's
# own SE3Control tracking the same curve travelled at the same speed is the baseline (run
# `se3`), measured with the same distance to the curve. Needs the extra: pip install "vfnav[rotorpy]".
name: rotorpy-knot
title: RotorPy hummingbird on the knot (vector field vs SE3)
thesis: "5.2.1, Fig. 5.1-5.2 (on RotorPy)"
description: >
  The knot (5.2) scaled by 0.5 and lifted to 1.5 m fits a room (about 3 x 3 x 1 m). The
  hummingbird (0.5 kg) starts in a level hover 0.7 m from it and follows it at 1.5 m/s with
  G = (2/pi) atan(3 D), k_v = 6, k_beta = 15 and RotorPy's rate-loop gain k_w = 50; the
  controller compensates the still-air drag model of the vehicle. Measured with RotorPy 3.0.0
  (12 s, from 4 s on): RMS about 3 mm, max about 7 mm; RotorPy's SE3Control on the
  time-parametrized knot lags its reference by about 4 cm.
curve:
  type: named
  name: knot
  params: {scale: 0.5, offset_z: 1.5}
robot:
  type: rotorpy
  vehicle: hummingbird
  k_w: 50.0                # RotorPy ships 1 (far too slow for rate commands)
  drag: model              # the still-air drag of the vehicle's own parameters
field:
  speed: 1.5
  gain: {type: atan, k_f: 3.0}
controller:
  type: quadcopter
  k_v: 6.0
  k_beta: 15.0
  heading: 0.0
initial:
  position: [0.0, 0.0, 1.0]   # level hover at rest, 0.7 m from the knot
time:
  duration: 12.0
  control_rate: 100        # Hz
  substeps: 1              # RotorPy's step is 10 ms: its rate loop runs once per step
convergence:
  distance: 0.05
  settle: 1.0
  transient: 4.0           # RMS and max are measured from 4 s on (at most half the run)
runs:
  - label: vector-field
    title: vfnav vector field on RotorPy's hummingbird
  - label: se3
    title: RotorPy SE3Control, time-parametrized curve
    role: baseline
    robot: {type: rotorpy, vehicle: hummingbird, input: motor_speeds}
    controller: {type: se3}   # tracks the curve travelled at the field speed
checks:
  - metric: finite
    equals: true
    note: every logged position, distance, command and signal is finite
  - metric: converged
    equals: true
  - metric: distance_rms_after_transient
    max: 0.015
    note: measured about 3 mm; unmodelled drag and lift and the 10 ms rate loop remain
  - metric: distance_max_after_transient
    max: 0.025
    note: measured about 7 mm
  - metric: distance_rms_after_transient
    run: se3
    max: 0.2
    note: RotorPy's SE3Control tracks (reported; it lags its moving reference by cm)
  - metric: distance_rms_after_transient
    name: vector-field-beats-se3
    max: se3/distance_rms_after_transient
    note: the path follower stays closer to the curve than the trajectory tracker
outputs:
  figures: [path, distance_comparison, quad_errors, velocity, controls]
  frames: 80
