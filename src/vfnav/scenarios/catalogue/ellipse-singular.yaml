# Rezende (2022), Section 3.3.1, Figure 3.2: trajectories started next to the set of points
# with two closest points (the segment inside the ellipse) never reach it, with G-bar(D, E)
# of (3.45) and with G(D) of (3.47) and delta_0 = b^2/a = 0.72.
name: ellipse-singular
title: "Ellipse: trajectories started next to the singular set"
thesis: "3.3.1, Fig. 3.2"
description: >
  The ellipse a = 2.0, b = 1.2 has reach delta_0 = b^2/a = 0.72 (computed by the library). Points
  on the segment |x| <= a - b^2/a = 1.28 of the major axis have two closest points. Trajectories
  started 3 cm from it move away and converge to the ellipse, with either gain.
curve:
  type: named
  name: ellipse
  params: {a: 2.0, b: 1.2}
robot:
  type: single_integrator
  dim: 2
field:
  speed: 1.0               # not given
  gain: {type: singular_aware}
controller:
  type: velocity
initial:
  positions: [[-1.0, 0.03], [-0.4, -0.03], [0.0, 0.03], [0.5, -0.03], [1.0, 0.03], [1.2, -0.03]]
runs:
  - label: gbar-3-45
    title: "G-bar(D, E) (3.45)"
  - label: reach-3-47
    title: "G(D) (3.47), delta_0 = 0.72"
    field:
      speed: 1.0
      gain: {type: reach_quadratic, delta_0: reach}
time:
  duration: 6.0
  control_rate: 50
  substeps: 1
convergence:
  distance: 0.01
  settle: 1.0            # the max after convergence is taken from 1 s after D first got there
checks:
  - metric: singular_clearance_min
    min: 0.02
    note: started 3 cm from the green set, no trajectory gets closer than 2 cm (sampling slack 1 cm)
  - metric: converged
    equals: true
outputs:
  figures: [field_grid]
