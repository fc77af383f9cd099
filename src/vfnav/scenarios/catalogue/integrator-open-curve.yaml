# An open curve in a scenario file: the field's stop ramp brings the robot to rest at the final
# end, and the run ends there with the signal `finished` (VectorField.finished).
name: integrator-open-curve
title: Double integrator along an open S-curve, stopping at its end
thesis: "3.2 (the field (3.29) on an open curve, with vfnav's stop ramp at the end)"
description: >
  A double integrator (4.3), k_v = 3, starts 1 m off an open S-shaped spline through five
  waypoints, converges to it and travels it at v_r = 0.8 m/s. Near the final end vfnav's stop
  ramp fades the tangential term, so the robot slows down and comes to rest at the end point;
  field.stop_at_end ends the run once the robot is within 2 cm of the end (distance plus the
  arc length left) at a speed below 2 cm/s. The run then stops before its 60 s with the signal
  finished = 1, which the metrics count as completed, not as a failure. The thesis' curves are
  closed; this is the open-curve case of its field.
curve:
  type: waypoints
  waypoints:
    - [0.0, 0.0]
    - [2.0, 1.5]
    - [4.0, 0.0]
    - [6.0, -1.5]
    - [8.0, 0.0]
  closed: false
robot: {type: double_integrator, dim: 2}
field:
  speed: 0.8
  gain: {type: atan, k_f: 2.0}
  stop_at_end: 0.02        # m (and m/s for the speed)
controller: {type: acceleration, k_v: 3.0}
initial: {position: [0.5, -1.0]}
time: {duration: 60.0, control_rate: 50, substeps: 4}
convergence: {distance: 0.02}
checks:
  - metric: reached_end
    equals: true
    note: the run ended at the end of the curve (the policy's finished signal), before 60 s
  - metric: time_end
    max: 30.0
    note: it stopped early (about 16 s for the 10.5 m of curve plus the approach)
  - metric: finished
    equals: true
    note: a run that stopped at the end of its open curve counts as completed
  - metric: converged
    equals: true
  - metric: distance_max_after_convergence
    max: 0.05
    note: once on the curve it stays within 5 cm while travelling it
outputs:
  figures: [path, distance, velocity]
