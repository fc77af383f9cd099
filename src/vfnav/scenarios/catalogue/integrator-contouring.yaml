# Rezende (2022), Section 3.4, Figures 3.5-3.6: the navigation field (3.72) with its three
# regions, the contouring field Psi (3.70) with the auxiliary field A constant, A = Phi (what
# (3.72) prescribes) and the curve's tangent; and where A = Phi stalls.
name: integrator-contouring
title: "Contouring a disc on the path: A constant, A = Phi, A = tangent (3.72)"
thesis: "3.4, (3.64)-(3.72), Fig. 3.5-3.6"
description: >
  A single integrator follows an ellipse (semi-axes 6 m and 3 m) counter-clockwise at v_r =
  1 m/s; a disc of radius R = 0.5 m sits centred on the path at (0, -3), where the path is
  nearly straight, lambda = 0.5 m, D_in = 0.7 m, D_in0 = 1.0 m. The field_regions figure draws
  the field's arrows over the three regions of (3.72): Phi (blue), the normalized blend
  (green), Psi (yellow), as in Fig. 3.6.
  a-constant: A = [1, 0.5], a constant auxiliary field as in the top of Fig. 3.5: the contour
  direction is set by A alone, here over the inner side. a-phi: A = Phi with k_f = 1, so
  k_f (R + lambda) = 1 < pi/2: Phi's pull back to the curve is weaker than the curvature of the
  contour circle, T_lambda keeps its side and the robot goes round. a-phi-stall: A = Phi with
  k_f = 2.5, k_f (R + lambda) = 2.5 > pi/2 (and a-phi-stall-4: k_f = 4), evaluated as the
  thesis writes (3.72), afresh at each step (`commit_side: false`): where Phi points at the
  disc T_lambda turns back towards that point from both sides, and the robot that reaches it
  stays there for good, chattering in front of the disc (its command flips from side to side
  every control step: speed v_r, net speed about 0); the thesis notes that A = Phi cannot
  ensure Pi A != 0 in (3.67) and leaves it to future work. a-phi-committed: the same k_f = 2.5
  with vfnav's default obstacle pass, which keeps the side chosen when the contour starts until
  the robot leaves the disc's influence: it goes round. a-tangent: A = the curve's tangent at
  the closest point (the thesis' ROS library, vfnav's default), k_f = 2.5: no such point, the
  robot contours the disc and returns to the curve. (On a circle of radius 3 m through the
  disc the curvature breaks the symmetry and the A = Phi robot escapes after a pause: the
  stall needs the path to meet the disc nearly straight.) The checks read the robot's
  progress (laps) and net speed at the end, not any stall detection of the field.
curve:
  type: named
  name: ellipse
  params: {a: 6.0, b: 3.0}
obstacles:
  - {type: sphere, center: [0.0, -3.0], radius: 0.5}
robot: {type: single_integrator, dim: 2}
field:
  speed: 1.0
  gain: {type: atan, k_f: 2.5}
  avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: field}
controller: {type: velocity}
initial: {position: [-6.0, 0.0]}      # on the curve, a quarter turn before the disc
time: {duration: 45.0, control_rate: 50, substeps: 2}
convergence: {distance: 0.05}
runs:
  - label: a-constant
    title: "A = [1, 0.5] constant, k_f = 2.5"
    field:
      speed: 1.0
      gain: {type: atan, k_f: 2.5}
      avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: [1.0, 0.5]}
  - label: a-phi
    title: "A = Phi, k_f = 1 (k_f rho < pi/2)"
    field:
      speed: 1.0
      gain: {type: atan, k_f: 1.0}
      avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: field}
  - label: a-phi-stall
    title: "A = Phi, k_f = 2.5, no pass: stalls"
    field:
      speed: 1.0
      gain: {type: atan, k_f: 2.5}
      avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: field, commit_side: false}
  - label: a-phi-stall-4
    title: "A = Phi, k_f = 4, no pass: stalls"
    field:
      speed: 1.0
      gain: {type: atan, k_f: 4.0}
      avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: field, commit_side: false}
  - label: a-phi-committed
    title: "A = Phi, k_f = 2.5, side kept"
    field:
      speed: 1.0
      gain: {type: atan, k_f: 2.5}
      avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: field}
  - label: a-tangent
    title: "A = tangent, k_f = 2.5"
    field:
      speed: 1.0
      gain: {type: atan, k_f: 2.5}
      avoidance: {lam: 0.5, D_in: 0.7, D_in0: 1.0, auxiliary: tangent}
checks:
  - metric: obstacle_clearance_min
    min: 0.45
    note: no run comes closer than lambda = 0.5 m to the disc, to 0.05 m (the field converges
      to the contour circle at the gain's rate, starting inside D_in)
  - metric: laps
    name: stall-makes-no-progress
    run: a-phi-stall
    max: 0.3
    note: the robot never gets past the disc (the disc is a quarter lap from the start)
  - metric: net_speed_final
    name: stall-stands-still
    run: a-phi-stall
    max: 0.05
    note: at the end it gets nowhere (net speed over the last second below 5% of v_r)
  - metric: laps
    name: stall-4-makes-no-progress
    run: a-phi-stall-4
    max: 0.3
  - metric: net_speed_final
    name: stall-4-stands-still
    run: a-phi-stall-4
    max: 0.05
  - metric: laps
    name: a-phi-passes
    run: a-phi
    min: 1.2
    note: with k_f (R + lambda) < pi/2 the robot goes round the disc (1.5 laps in 45 s)
  - metric: laps
    name: a-phi-committed-passes
    run: a-phi-committed
    min: 1.2
    note: the same gain as a-phi-stall, with the side kept for the pass, goes round
  - metric: laps
    name: tangent-passes
    run: a-tangent
    min: 1.2
  - metric: laps
    name: constant-passes
    run: a-constant
    min: 1.2
outputs:
  figures: [field_regions, path, obstacle_distance]
