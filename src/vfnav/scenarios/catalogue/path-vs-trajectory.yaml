# Rezende (2022), Section 2.1.1, Figure 2.2: three practical failures that upset a trajectory
# tracker but not a path follower: a start far from the reference, a motion failure, and
# saturation of the velocity.
name: path-vs-trajectory
title: Path following against trajectory tracking
thesis: "2.1.1, Fig. 2.2"
description: >
  A single integrator with reference speed 1 on a closed curve (an ellipse with semi-axes 2.5 m
  and 1.5 m, chosen). Trajectory tracker u = r'(t) + k (r(t) - x) against the vector field, in
  three cases: far start, a stop of 3 s, saturation at 0.9 m/s. The tracker rushes (far start,
  stop) or cuts corners (saturation); the path follower stays on the curve at its speed.
curve:
  type: named
  name: ellipse
  params: {a: 2.5, b: 1.5}
robot:
  type: single_integrator
  dim: 2
field:
  speed: 1.0
  gain: {type: atan, k_f: 2.0}   # not given
controller:
  type: velocity
initial:
  position: [2.5, 0.0]
runs:
  - {label: follower-far, title: path follower, group: far start, initial: {position: [-3.0, -2.5]}}
  - {label: tracker-far, title: trajectory tracker, group: far start, role: baseline, initial: {position: [-3.0, -2.5]}, controller: {type: trajectory_tracker, k: 1.0}}
  - {label: follower-stop, title: path follower, group: "stop for 3 s", failures: [[5.0, 8.0]]}
  - {label: tracker-stop, title: trajectory tracker, group: "stop for 3 s", role: baseline, failures: [[5.0, 8.0]], controller: {type: trajectory_tracker, k: 1.0}}
  - {label: follower-saturated, title: path follower, group: "saturation at 0.9", saturation: 0.9}
  - {label: tracker-saturated, title: trajectory tracker, group: "saturation at 0.9", role: baseline, saturation: 0.9, controller: {type: trajectory_tracker, k: 1.0}}
time:
  duration: 20.0
  control_rate: 50
  substeps: 1
convergence:
  distance: 0.01
  settle: 2.0            # the max after convergence is taken from 2 s after D first got there
checks:
  - metric: speed_max
    max: 1.01
    note: the path follower never exceeds its speed of 1
  - metric: distance_max_after_convergence
    max: 0.01
    note: the path follower stays on the curve (the stop and the saturation do not matter)
  - metric: speed_max
    run: tracker-far
    min: 2.0
    note: the tracker rushes towards its far reference
  - metric: speed_max
    run: tracker-stop
    min: 2.0
    note: the tracker rushes after the stop
  - metric: distance_max
    run: tracker-stop
    min: 0.2
    note: cutting across the curve to catch up
  - metric: distance_final
    run: tracker-saturated
    min: 0.05
    note: saturated below the reference speed, the tracker cuts corners for ever
outputs:
  figures: [comparison]
  animate_runs: [follower-stop, tracker-stop]
