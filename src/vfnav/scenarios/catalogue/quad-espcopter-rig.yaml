# Rezende (2022), Section 5.2.4, Figures 5.11-5.13: quad-espcopter flown through the rig of
# Fig. 5.11: motion capture at 180 Hz, velocity estimated from the poses, commands at 90 Hz
# with the communication delay the thesis reports (about 5 ms).
name: quad-espcopter-rig
title: ESPcopter through the motion-capture rig of Fig. 5.11
thesis: "5.2.4, Fig. 5.11-5.13"
description: >
  The rig of Fig. 5.11 in simulation: the controller never sees the true state. OptiTrack
  gives the pose at 180 Hz; the ground computer estimates the velocity from it (the ROS node's
  filter, vfnav.adapters.ros.VelocityEstimator, time constant 20 ms, so the estimate lags by
  about 20 ms); the Acro commands reach the drone at 90 Hz after a delay of 5 ms (the thesis:
  "in the order of 5 ms"; here rounded up to 4 steps of 1/720 s, 5.6 ms). Over the 57 s the
  largest D after convergence grows from 0.033 m (quad-espcopter, exact state) to 0.042 m,
  still far inside the 0.21 m of (4.29), which does not model these effects. Everything else
  is quad-espcopter:
  A 39.5 g quadcopter starts resting on the floor at [-0.45, 0.78, 0.02] and takes off by itself.
  The curve (5.7) as printed, [-1.2 cos s - 0.3, 0.75 sin 2s + 0.1, 0.6], crosses itself at
  [-0.3, 0.1, 0.6] (a figure eight, not the ellipse the text calls it), so the closest point is
  searched locally (5.1). With Delta_omega = 0.65 rad/s and Delta_tau = 0.008 N,
  Proposition 5 (4.29) bounds D (0.21 m in the thesis).
curve:
  type: named
  name: espcopter
robot:
  type: quadcopter
  mass: 0.0395
  floor: true
  floor_height: 0.02       # the drone rests on the floor with its markers 2 cm up
field:
  speed: 0.8
  gain: {type: atan, k_f: 2.5}
  closest: local           # (5.1): keeps the branch at the crossing of the eight
controller:
  type: quadcopter
  k_v: 8.0
  k_beta: 4.0
disturbances:
  - {type: random_bounded, input: body_rates, bound: 0.65, hold: 0.05, seed: 1}
  - {type: random_bounded, input: force, bound: 0.008, hold: 0.05, seed: 2}
initial:
  position: [-0.45, 0.78, 0.02]
time:
  duration: 57.0
  control_rate: 90         # the ESPcopter received Acro commands at 90 Hz
  substeps: 8              # dt = 1/720 s: the 180 Hz poses every 4 steps
measurement:
  rate: 180                # OptiTrack poses
  velocity: estimated      # from the pose stream, as the ROS node does
  time_constant: 0.02
  delay: 0.005             # communication delay of the commands
bound:
  type: quadcopter         # Proposition 5 (4.29)
  delta_omega: 0.65
  delta_tau: 0.008
  # tau_max is not given; 0.43 N (1.1 m g, about the largest thrust the vehicle uses while
  # following) reproduces the thesis' 0.21 m.
  thrust_max: 0.43
convergence:
  distance: bound
  settle: 2.0            # the max after convergence is taken from 2 s after entering the tube
checks:
  - metric: converged
    equals: true
    note: the drone takes off by itself and reaches the tube
  - metric: distance_max_after_convergence
    max: distance_bound
    note: D stays inside the bound of Proposition 5 (Fig. 5.13) with the rig's sampling,
      estimated velocity and delay, which the bound does not model
  - metric: branch_switches
    equals: 0
    note: the crossing of the eight is passed on the same branch
outputs:
  figures: [path, distance, quad_errors]
  tube: true
