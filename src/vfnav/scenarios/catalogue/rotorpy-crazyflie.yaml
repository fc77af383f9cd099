# Rezende (2022), Section 5.2.3.2, Figures 5.8-5.10: the eight (5.7) that the ESPcopter flew,
# as printed (2.4 x 1.5 m), flown by RotorPy's crazyflie: a harder plant (30 g, 72 ms motors,
# thrust/weight about 2). The eight crosses itself, so the controller uses the local
# closest-point search (Section 5.1). Needs the extra: pip install "vfnav[rotorpy]".
name: rotorpy-crazyflie
title: RotorPy crazyflie on the eight (5.7) with local search
thesis: "5.2.3.2, Fig. 5.8-5.10 (on RotorPy)"
description: >
  The crazyflie starts in a level hover at (0.9, 0.1, 0.8), 0.2 m above the eight's right
  lobe, and follows it at 0.5 m/s with k_f = 3, k_v = 4, a gentle attitude gain k_beta = 6
  and RotorPy's rate-loop gain k_w = 30 (k_beta = 8 with k_w = 50 tumbles). Measured with
  RotorPy 3.0.0 (from 5 s on): RMS about 1 mm, max about 2 mm; RotorPy's SE3Control about
  9 mm / 2 cm.
curve:
  type: named
  name: espcopter          # the eight (5.7)
robot:
  type: rotorpy
  vehicle: crazyflie
  k_w: 30.0
field:
  speed: 0.5
  gain: {type: atan, k_f: 3.0}
  closest: local           # (5.1): keep the branch where the eight crosses itself
controller:
  type: quadcopter
  k_v: 4.0
  k_beta: 6.0
initial:
  position: [0.9, 0.1, 0.8]
time:
  duration: 12.0
  control_rate: 100
  substeps: 1              # RotorPy's step is 10 ms: its rate loop runs once per step
convergence:
  distance: 0.05
  settle: 1.0
  transient: 5.0
runs:
  - label: vector-field
    title: vfnav vector field on RotorPy's crazyflie
  - label: se3
    title: RotorPy SE3Control, time-parametrized curve
    role: baseline
    robot: {type: rotorpy, vehicle: crazyflie, input: motor_speeds}
    controller: {type: se3}   # tracks the curve travelled at the field speed
checks:
  - metric: finite
    equals: true
  - metric: converged
    equals: true
  - metric: distance_rms_after_transient
    max: 0.01
    note: measured about 1 mm
  - metric: distance_max_after_transient
    max: 0.02
    note: measured about 2 mm
  - metric: distance_rms_after_transient
    run: se3
    max: 0.1
    note: RotorPy's SE3Control on the same eight (reported)
outputs:
  figures: [path, distance_comparison, quad_errors, velocity, controls]
  frames: 80
