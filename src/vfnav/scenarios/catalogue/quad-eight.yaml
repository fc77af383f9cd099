# Rezende (2022), Section 5.2.3.1, Figures 5.5-5.7: the DJI drone follows the eight (5.5); the
# velocity error ||Phi - v|| estimated at 0.81 m/s gives the invariant tube (5.4) of 0.89 m.
name: quad-eight
title: Quadcopter on the eight curve with its invariant tube
thesis: "5.2.3.1, Fig. 5.5-5.7"
description: >
  A quadcopter (m = 2.88 kg) follows the eight (5.5) from x(0) = [-8.2, -16.1, 4.7] with
  v_r = 1.2 m/s, k_f = 2, k_v = 1. A random force disturbance (standing for the wind, the
  localization errors and the inner loops of the real drone) keeps ||Phi - v|| below about
  0.81 m/s; with Delta_v = 0.81 m/s the tube (5.4) has radius 0.893 m, and D stays inside it
  once it has entered.
curve:
  type: named
  name: eight              # [c1 cos s, c2 sin 2s, h0 + c3 sin s], c1 = 6, c2 = 3, c3 = 1, h0 = 5
robot:
  type: quadcopter
  mass: 2.88
  drag: 0.0                # not given
field:
  speed: 1.2
  gain: {type: atan, k_f: 2.0}
controller:
  type: quadcopter
  k_v: 1.0
  k_beta: 3.0              # not given (the DJI's stabilized mode used k_beta only for yaw)
disturbances:
  # Chosen so that ||Phi - v|| stays below the thesis' Delta_v = 0.81 m/s after convergence:
  # a force of at most 0.6 m * 1 m/s^2 that changes every 2 s (|Phi - v| <= |f| / (m k_v)).
  - {type: random_bounded, input: force, bound: 1.728, hold: 2.0, seed: 3}
initial:
  position: [-8.2, -16.1, 4.7]
time:
  duration: 95.0
  control_rate: 100
  substeps: 2
bound:
  type: velocity_tube      # (5.4): tan(pi/2 Delta_v / (v_r - v_m)) / k_f = 0.893 m
  delta_v: 0.81
convergence:
  distance: bound          # converged = inside the tube
  settle: 5.0            # the max after convergence is taken from 5 s after entering it
checks:
  - metric: converged
    equals: true
  - metric: distance_bound
    max: 0.894
    note: the thesis' tube, 0.89 m (0.893 unrounded)
  - metric: distance_max_after_convergence
    max: distance_bound
    note: once D is below the bound it does not go back above (Fig. 5.6)
  - metric: speed_error_max_after_convergence
    max: 0.81
    note: the velocity error stays below Delta_v
outputs:
  figures: [path, distance, velocity]
  tube: true
