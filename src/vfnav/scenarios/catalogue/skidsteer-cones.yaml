# Rezende (2022), Section 5.3.2.3, Figure 5.27: cones placed on the path while the robot runs,
# seen through a planar range scanner, are contoured with the navigation field (3.72).
name: skidsteer-cones
title: Skid-steer robot contouring cones seen by its scanner
thesis: "5.3.2.3, Fig. 5.27"
description: >
  The robot follows the lemniscate (a = 4 m, b = 0.8 m) with the local closest-point search
  (5.1). Two cones appear on the path ahead of it; the closest obstacle point comes from a
  simulated range scan. One cone is contoured clockwise, the other counter-clockwise; the
  distance to the curve grows while contouring and shrinks after.
curve:
  type: named
  name: lemniscate
  params: {a: 4.0, b: 0.8}
obstacles:
  # Not given: two cones (radius 0.15 m) placed on the path while the robot runs, one just left
  # of the path (passed on its right: counter-clockwise), one just right of it (clockwise).
  - {type: sphere, center: [2.011, 0.671], radius: 0.15, appear_at: 1.0}    # 0.1 m left of s = 0.75, reached after about 6 s
  - {type: sphere, center: [-1.149, 0.456], radius: 0.15, appear_at: 20.0}  # 0.1 m right of s = 4.2, reached after about 28 s
sensing:
  type: range_scanner
  n_beams: 360
  max_range: 4.0
robot:
  type: skid_steer
  d: 0.3
field:
  speed: 0.5
  gain: {type: atan, k_f: 2.5}
  closest: local
  avoidance:
    lam: 0.7
    D_in: 1.2
    D_in0: 1.2             # D_in0 = D_in: no blend between Phi and Psi
    auxiliary: tangent     # as the thesis' ROS library (see quad-obstacles)
controller:
  type: feedback_linearization
initial:
  position: [3.7, -0.6]    # not given: beside the right end of the curve, heading along it
  heading: 1.5708
time:
  duration: 60.0
  control_rate: 20
  substeps: 2
convergence:
  distance: 0.05
checks:
  - metric: obstacle_clearance_min
    min: 0.55
    note: the control point keeps about lambda = 0.7 m from the cones (0.15 m slack)
  - metric: contour_directions
    equals: [ccw, cw]
    min_duration: 35
    note: one cone contoured counter-clockwise, the other clockwise
  - metric: distance_max_after_convergence
    min: 0.3
    note: the distance to the curve grows while contouring
  - metric: distance_final
    max: 0.1
    min_duration: 55
    note: and shrinks after (the full run ends past both cones)
outputs:
  figures: [path, obstacle_distance, snapshots]
  snapshots: [9.0, 32.0, 60.0]
