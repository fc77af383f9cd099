# Rezende (2022), Section 5.3.1.1, Figure 5.18: curves shaped as the letters U, F, M, G, each a
# sequence of 1000 points, with the gain (3.45) that keeps trajectories away from the points
# with several closest points (drawn in green).
name: integrator-letters
title: Single integrator on the letters U, F, M and G
thesis: "5.3.1.1, Fig. 5.18"
description: >
  Each letter is a closed polyline of 1000 points. The field uses G-bar(D, E) (3.45), E being the
  distance to the set of points with more than one closest point (green). No trajectory reaches
  that set, and D goes to zero.
curve:
  type: named
  name: letter_U
  params: {n_points: 1000, height: 2.0}   # height not given: 2 m letters
robot:
  type: single_integrator
  dim: 2
field:
  speed: 0.5               # not given
  gain: {type: singular_aware}
controller:
  type: velocity
initial:
  positions: [[-0.5, 2.4], [0.85, 1.9], [2.2, -0.4], [0.75, 0.9], [0.26, 1.1]]   # chosen: each 5 cm or more from the green set
runs:
  - label: letter-u
    title: U
  - label: letter-f
    title: F
    curve: {type: named, name: letter_F, params: {n_points: 1000, height: 2.0}}
    initial:
      positions: [[-0.5, 2.4], [1.25, 1.15], [1.0, -0.3], [0.3, 1.5], [1.6, 2.3]]
  - label: letter-m
    title: M
    curve: {type: named, name: letter_M, params: {n_points: 1000, height: 2.0}}
    initial:
      positions: [[1.05, 0.2], [-0.4, 1.0], [2.4, 1.2], [0.95, 2.4], [1.3, 1.05]]
  - label: letter-g
    title: G
    curve: {type: named, name: letter_G, params: {n_points: 1000, height: 2.0}}
    initial:
      positions: [[2.0, 1.5], [0.85, 0.95], [-0.4, 1.05], [1.9, -0.3], [0.26, 1.1]]
time:
  duration: 12.0
  control_rate: 50
  substeps: 1
convergence:
  distance: 0.01
  settle: 1.0            # the max after convergence is taken from 1 s after D first got there
checks:
  - metric: singular_clearance_min
    min: 0.03
    note: started 5 cm or more from the green set, no trajectory comes closer than 3 cm (the samples of the set are about 1 cm apart)
  - metric: converged
    equals: true
outputs:
  figures: [field_grid]
