# Rezende (2022), Section 5.2.2, Figures 5.3 and 5.4: a quadcopter follows (5.3) while it
# contours spherical obstacles with the navigation field (3.72).
name: quad-obstacles
title: Quadcopter contouring spherical obstacles
thesis: "5.2.2, Fig. 5.3-5.4"
description: >
  The quadcopter (m = 1 kg) follows r(s) = [2 cos s, 2 sin s, 0.2 cos 6s] (5.3) with the
  navigation field: lambda = 0.4 m, D_in = 0.55 m, D_in0 = 0.7 m. One obstacle stands on the way
  from the start, two on the curve. D_o approaches lambda from above; one obstacle on the curve
  is contoured from below, the other from above; D grows while contouring and shrinks after.
curve:
  type: named
  name: ripple_circle      # [R cos s, R sin s, A cos(6 s)], R = 2, A = 0.2 (5.3)
obstacles:
  # The thesis does not give the obstacles; these are chosen as it describes them.
  - {type: sphere, center: [0.0, -3.95, 0.75], radius: 0.3}    # on the way from the start
  - {type: sphere, center: [-2.0, 0.0, 0.32], radius: 0.25}    # on the curve, centre 0.12 m above it: contoured from below
  - {type: sphere, center: [2.0, 0.0, 0.08], radius: 0.25}     # on the curve, centre 0.12 m below it: contoured from above
robot:
  type: quadcopter
  mass: 1.0
  drag: 0.0                # not given in the thesis
field:
  speed: 0.5
  gain: {type: atan, k_f: 4.0}
  avoidance:
    lam: 0.4
    D_in: 0.55
    D_in0: 0.7
    # The thesis ran this simulation with its ROS library vectorfield_stack, whose auxiliary
    # field A of (3.67) is the curve's tangent; with A = Phi and k_f = 4 the contour stalls at
    # an obstacle centred on the curve ((2/pi) k_f (r + lambda) > 1, see NavigationField).
    auxiliary: tangent
controller:
  type: quadcopter
  k_v: 4.0
  k_beta: 8.0
initial:
  position: [0.0, -5.5, 1.5]    # not given: D(0) = 3.9 m, the thesis' "approximately 3.8 m"
time:
  duration: 70.0            # not given: the approach and a lap past both obstacles on the curve
  control_rate: 50          # not given (the navigation field's derivatives are costly)
  substeps: 4
convergence:
  distance: 0.1
checks:
  - metric: obstacle_clearance_min
    min: 0.3
    note: D_o approaches lambda = 0.4 m from above and never gets below a robot safety radius of 0.3 m (chosen)
  - metric: contour_directions
    equals: [above, below]
    min_duration: 60
    note: one obstacle on the curve contoured from above, the other from below
  - metric: distance_max_after_convergence
    min: 0.2
    min_duration: 40
    note: D grows while an obstacle on the curve is contoured
  - metric: converged
    equals: true
    min_duration: 30
    note: D shrinks again after the obstacles (the run ends on the curve)
outputs:
  figures: [path, obstacle_distance, snapshots]
  snapshots: [5.0, 20.0, 45.0, 70.0]
