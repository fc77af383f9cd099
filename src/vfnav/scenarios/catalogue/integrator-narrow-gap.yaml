# Section 3.4, (3.72), and its limit: a gap between two obstacles narrower than 2 lambda.
name: integrator-narrow-gap
title: Single integrator stopping before a gap too narrow for its clearance
thesis: "3.4, (3.61)-(3.72)"
description: >
  A single integrator follows a straight path that runs between a disc (radius 0.3 m) and a
  wall, 0.4 m apart: narrower than 2 lambda = 0.6 m, so no way through keeps lambda from both.
  The thesis' navigation field (3.72) takes the robot through the gap at 0.2 m from each;
  vfnav's keeps it clear of the obstacle it does not contour and, finding no way on, stops it
  before the gap with the stop reason `blocked`, at no less than lambda from either. Not from
  the thesis: the case its Section 3.4 leaves open.
curve:
  type: points
  points: [[-4.0, 0.0], [0.0, 0.0], [4.0, 0.0]]
  closed: false
obstacles:
  - {type: sphere, center: [0.0, 0.5], radius: 0.3}           # its lowest point at y = 0.2 m
  - {type: box, center: [0.0, -0.7], half_extents: [1.0, 0.5]}  # a wall, its top at y = -0.2 m
robot: {type: single_integrator, dim: 2}
field:
  speed: 0.5
  gain: {type: atan, k_f: 2.0}
  avoidance: {lam: 0.3, D_in: 0.45, D_in0: 0.6}
controller: {type: velocity}
initial: {position: [-3.0, 0.0]}
time: {duration: 15.0, control_rate: 50}
convergence: {distance: 0.02}
checks:
  - metric: blocked
    equals: true
    note: the run ends with the stop reason blocked, before the gap
  - metric: obstacle_clearance_min
    min: 0.3
    note: the robot never comes closer than lambda = 0.3 m to the disc or the wall
  - metric: finite
    equals: true
    note: no NaN or infinity up to the stop
outputs:
  figures: [path, obstacle_distance]
