# Rezende (2022), Section 5.3.2.1, Figures 5.23-5.24: the EspeleoRobo (skid steer, feedback
# linearization (2.1) and wheel map (5.9)) on an ellipse with motion-capture pose.
name: diffdrive-ellipse
title: Skid-steer robot on an ellipse with exact pose
thesis: "5.3.2.1, Fig. 5.23-5.24"
description: >
  The control point d = 0.3 m ahead of the robot follows the ellipse (semi-axes 1.7 m and 1.0 m)
  at v_r = 0.3 m/s with k_f = 3. With exact pose the distance stays below 2 cm after convergence.
curve:
  type: named
  name: ellipse
  params: {a: 1.7, b: 1.0}
robot:
  type: skid_steer
  a: 0.43
  b: 0.36
  d: 0.3
field:
  speed: 0.3
  gain: {type: atan, k_f: 3.0}
controller:
  type: feedback_linearization
initial:
  position: [0.3, -0.4]    # not given: the robot's centre inside the ellipse
  heading: 0.0
time:
  duration: 60.0           # about two laps
  control_rate: 50
  substeps: 2
convergence:
  distance: 0.01
  settle: 5.0            # the max after convergence is taken from 5 s after D first got there
checks:
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: 0.02
    note: D below 2 cm after convergence (Fig. 5.24)
outputs:
  figures: [path, distance]
