# Rezende (2022), Section 5.2.1 and Proposition 5 (bounded disturbance, bounded distance),
# flown on RotorPy: the hummingbird follows the knot (5.2) in a steady 2.2 m/s wind that
# the controller never reads (it sees only position, velocity and attitude). The SE3 baseline
# flies in the same wind. Needs the extra: pip install "vfnav[rotorpy]".
name: rotorpy-knot-wind
title: RotorPy hummingbird on the knot in an unseen wind
thesis: "5.2.1, Prop. 5, Fig. 5.1-5.2 (on RotorPy)"
description: >
  As rotorpy-knot, with RotorPy's constant wind (2, 1, 0) m/s. The rotor drag of the relative
  air (about 0.5 N on a 0.5 kg vehicle) is a force disturbance the controller does not model:
  D stays bounded, with a steady offset (measured RMS about 7 cm, max about 10 cm), instead of
  going to zero.
curve:
  type: named
  name: knot
  params: {scale: 0.5, offset_z: 1.5}
robot:
  type: rotorpy
  vehicle: hummingbird
  k_w: 50.0
  drag: model              # still-air model: the wind is not in it
  wind: {type: constant, vector: [2.0, 1.0, 0.0]}   # m/s, world frame, never read
field:
  speed: 1.5
  gain: {type: atan, k_f: 3.0}
controller:
  type: quadcopter
  k_v: 6.0
  k_beta: 15.0
initial:
  position: [0.0, 0.0, 1.0]
time:
  duration: 12.0
  control_rate: 100
  substeps: 1              # RotorPy's step is 10 ms: its rate loop runs once per step
convergence:
  distance: 0.15           # within 15 cm counts as converged in the wind
  settle: 1.0
  transient: 4.0
runs:
  - label: vector-field
    title: vfnav vector field on RotorPy's hummingbird
  - label: se3
    title: RotorPy SE3Control, time-parametrized curve
    role: baseline
    robot: {type: rotorpy, vehicle: hummingbird, input: motor_speeds,
            wind: {type: constant, vector: [2.0, 1.0, 0.0]}}   # the same wind
    controller: {type: se3}   # tracks the curve travelled at the field speed
checks:
  - metric: finite
    equals: true
  - metric: distance_rms_after_transient
    max: 0.15
    note: bounded (measured about 7 cm)
  - metric: distance_max_after_transient
    max: 0.25
    note: within a quarter of the knot's 1 m height (measured about 10 cm)
  - metric: distance_rms_after_transient
    run: se3
    max: 0.5
    note: RotorPy's SE3Control in the same wind (reported)
outputs:
  figures: [path, distance_comparison, quad_errors, velocity, controls]
  frames: 80
