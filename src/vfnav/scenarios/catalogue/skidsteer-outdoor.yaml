# Rezende (2022), Section 5.3.2.4, Figure 5.28: outdoors, on rough ground, the robot slips
# (stands still for a few seconds now and then) without harm to the path following; a
# trajectory tracker under the same slips rushes after each one and leaves the path.
name: skidsteer-outdoor
title: Skid-steer robot outdoors, slipping now and then
thesis: "5.3.2.4, Fig. 5.28"
description: >
  Ellipse with semi-axes 12 m and 8 m, v_r = 0.65 m/s, k_f = 3, d = 0.2 m. The wheels slip four
  times (the robot stands still for 3 to 5 s). The path follower resumes on the curve; the
  trajectory tracker's reference keeps moving, so it rushes and cuts across after each slip.
curve:
  type: named
  name: ellipse
  params: {a: 12.0, b: 8.0}
robot:
  type: skid_steer
  d: 0.2
  slip: [[15.0, 19.0], [42.0, 47.0], [75.0, 78.0], [100.0, 104.0]]   # chosen (the second one just before the tip of the ellipse at t = 49 s)
field:
  speed: 0.65
  gain: {type: atan, k_f: 3.0}
controller:
  type: feedback_linearization
initial:
  position: [12.0, -0.2]   # on the curve at s = 0 (control point at [12, 0]), along it
  heading: 1.5708
runs:
  - label: path-follower
    title: path follower (vector field)
    group: same slips
  - label: trajectory-tracker
    title: trajectory tracker
    role: baseline
    group: same slips
    controller: {type: trajectory_tracker, k: 1.0}
time:
  duration: 130.0
  control_rate: 20
  substeps: 2
convergence:
  distance: 0.05
checks:
  - metric: distance_max_after_convergence
    max: 0.05
    note: slipping does no harm to the path following
  - metric: speed_max
    run: path-follower
    max: 0.7
    note: the path follower never goes faster than v_r
  - metric: speed_max
    run: trajectory-tracker
    min: 1.0
    note: the tracker rushes after each slip to catch its reference
  - metric: distance_max
    run: trajectory-tracker
    min: 0.2
    note: and leaves the path while it does
outputs:
  figures: [comparison, path]
  animate_runs: [path-follower, trajectory-tracker]
