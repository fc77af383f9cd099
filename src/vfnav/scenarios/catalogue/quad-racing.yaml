# Rezende (2022), Section 5.2.5, Figures 5.14-5.17: drone racing through gates at 7 m/s.
name: quad-racing
title: Drone racing through eight gates
thesis: "5.2.5, Fig. 5.14-5.17"
description: >
  A quadcopter (m = 1.5 kg, k_d = 0.1 N s/m, controller at 120 Hz) flies a closed path through
  eight gates at v_r = 7 m/s with k_f = 1, k_v = 1, k_beta = 2.5; the heading points the camera
  along the field. The path is a periodic quintic spline (C4) through the gate centres, smooth
  enough for the body-rate reference (the thesis' C1 polynomials caused the spikes it reports).
curve:
  type: waypoints
  # The gates of the AlphaPilot course are not given; these eight make a 150 m lap.
  waypoints:
    - [0.0, 0.0, 2.0]
    - [20.0, -5.0, 3.0]
    - [38.0, 5.0, 4.0]
    - [40.0, 22.0, 5.0]
    - [22.0, 30.0, 4.0]
    - [2.0, 26.0, 3.0]
    - [-14.0, 18.0, 3.5]
    - [-14.0, 4.0, 2.5]
  closed: true
  degree: 5
gates:                      # the same centres, facing along the path (yaw of its tangent)
  - {center: [0.0, 0.0, 2.0], yaw: -0.167}
  - {center: [20.0, -5.0, 3.0], yaw: -0.039}
  - {center: [38.0, 5.0, 4.0], yaw: 0.957}
  - {center: [40.0, 22.0, 5.0], yaw: 2.137}
  - {center: [22.0, 30.0, 4.0], yaw: -3.136}
  - {center: [2.0, 26.0, 3.0], yaw: -2.903}
  - {center: [-14.0, 18.0, 3.5], yaw: -2.156}
  - {center: [-14.0, 4.0, 2.5], yaw: -0.842}
robot:
  type: quadcopter
  mass: 1.5
  drag: 0.1
field:
  speed: 7.0
  gain: {type: atan, k_f: 1.0}
controller:
  type: quadcopter
  k_v: 1.0
  k_beta: 2.5
  heading: field           # the camera points along the field
initial:
  position: [-4.0, 1.0, 2.0]    # not given: at rest, 3 m before the first gate
time:
  duration: 45.0           # two laps
  control_rate: 120
  substeps: 2
convergence:
  distance: 0.5
checks:
  - metric: converged
    equals: true
  - metric: gate_miss_max
    max: 0.5
    min_duration: 25
    note: every gate is passed within 0.5 m of its centre (gates are 1.5 m wide)
  - metric: distance_max_after_convergence
    max: 1.0
outputs:
  figures: [path, velocity, attitude, controls]
