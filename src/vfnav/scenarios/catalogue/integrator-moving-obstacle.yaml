# Section 3.4: a moving obstacle, its translation given as formulas in t (a scenario file can
# also give waypoints with times: motion: {type: waypoints, times: [...], points: [...]}).
name: integrator-moving-obstacle
title: Single integrator contouring a moving disc
thesis: "3.4, (3.61)-(3.72)"
description: >
  A single integrator follows an ellipse while a disc of radius 0.3 m crosses its lower side
  at 0.2 m/s, meeting the robot head-on. The navigation field (3.72) contours the disc,
  feeding its velocity forward (the closest point's velocity in (3.61)), keeps at least lambda
  from it, and returns to the curve once it has passed. Not from the thesis (its experiments
  have static obstacles): the moving-obstacle case of Section 3.4.
curve:
  type: named
  name: ellipse
  params: {a: 2.0, b: 1.2}
obstacles:
  - type: sphere
    center: [-2.0, -1.2]
    radius: 0.3
    motion: {type: formula, coords: ["v*t", "0"], params: {v: 0.2}}   # m: added to the centre
robot: {type: single_integrator, dim: 2}
field:
  speed: 0.5
  gain: {type: atan, k_f: 2.0}
  avoidance: {lam: 0.3, D_in: 0.4, D_in0: 0.6, auxiliary: tangent}
controller: {type: velocity}
initial: {position: [2.0, -0.5]}
time: {duration: 40.0, control_rate: 50}
convergence: {distance: 0.02}
checks:
  - metric: obstacle_clearance_min
    min: 0.3
    note: the robot never comes closer than lambda to the moving disc
  - metric: distance_final
    max: 0.02
    note: back on the curve once the disc has passed
outputs:
  figures: [path, obstacle_distance, distance]
