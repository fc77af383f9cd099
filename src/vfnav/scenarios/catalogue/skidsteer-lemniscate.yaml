# Rezende (2022), Section 5.3.2.2, Figure 5.26: the EspeleoRobo on a lemniscate (5.10), with
# the local closest-point search (5.1) at the self-intersection.
name: skidsteer-lemniscate
title: Skid-steer robot on a lemniscate (self-intersecting)
thesis: "5.3.2.2, Fig. 5.26"
description: >
  The lemniscate (a = 4 m, b = 1.5 m) crosses itself at the origin. The closest point is searched
  near the previous one (5.1), so the robot passes the crossing without switching branch.
curve:
  type: named
  name: lemniscate
  params: {a: 4.0, b: 1.5}
robot:
  type: skid_steer
  d: 0.15
field:
  speed: 0.5
  gain: {type: atan, k_f: 3.0}
  closest: local
controller:
  type: feedback_linearization
initial:
  position: [4.6, -0.6]    # not given: off the curve, beside its right end
  heading: 1.57
time:
  duration: 90.0           # about two laps
  control_rate: 20
  substeps: 2
convergence:
  distance: 0.05
  settle: 5.0            # the max after convergence is taken from 5 s after D first got there
checks:
  - metric: branch_switches
    equals: 0
    note: no jump to the other branch at the crossing
  - metric: laps
    min: 0.55
    min_duration: 30
    note: the robot goes past the crossing
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: 0.1
outputs:
  figures: [path, distance]
