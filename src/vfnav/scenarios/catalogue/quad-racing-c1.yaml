# Rezende (2022), Section 5.2.5, Figures 5.14-5.17: quad-racing flown on the thesis' kind of
# path, a concatenation of polynomials that is only C1 where they join, beside the smooth one.
name: quad-racing-c1
title: "Drone racing: the thesis' C1 concatenation beside the smooth (C4) path"
thesis: "5.2.5, Fig. 5.14-5.17"
description: >
  quad-racing's drone, gates and gains (m = 1.5 kg, k_d = 0.1 N s/m, 120 Hz, v_r = 7 m/s,
  k_f = 1, k_v = 1, k_beta = 2.5, camera along the field) on two paths through the same eight
  gate centres. smooth: the periodic quintic spline (C4). c1: cubic pieces between the gates
  with Catmull-Rom tangents, continuous in position and tangent only, like the thesis' path
  ("continuity C1 on the transitions"). Section 4.1 needs a C3 curve: the body-rate reference
  (4.15) differentiates the field twice, so on the C1 path it jumps at every gate, the spikes
  of the red signals in Fig. 5.16-5.17 (controls_comparison: the commands of both runs).
  The thesis also blames the C1 path for its high position errors after gates 2 and 8; here
  D is not larger on the C1 path (0.23 m against 0.45 m after convergence in the 25 s test
  run): the jumps are in the commands, not in the distance. The checks compare the largest
  change of the command between two control steps on the two paths.
curve:
  type: waypoints
  # The gates of the AlphaPilot course are not given; these eight make a 150 m lap.
  waypoints:
    - [0.0, 0.0, 2.0]
    - [20.0, -5.0, 3.0]
    - [38.0, 5.0, 4.0]
    - [40.0, 22.0, 5.0]
    - [22.0, 30.0, 4.0]
    - [2.0, 26.0, 3.0]
    - [-14.0, 18.0, 3.5]
    - [-14.0, 4.0, 2.5]
  closed: true
  degree: 5
gates:                      # the same centres, facing along the path (yaw of its tangent)
  - {center: [0.0, 0.0, 2.0], yaw: -0.167}
  - {center: [20.0, -5.0, 3.0], yaw: -0.039}
  - {center: [38.0, 5.0, 4.0], yaw: 0.957}
  - {center: [40.0, 22.0, 5.0], yaw: 2.137}
  - {center: [22.0, 30.0, 4.0], yaw: -3.136}
  - {center: [2.0, 26.0, 3.0], yaw: -2.903}
  - {center: [-14.0, 18.0, 3.5], yaw: -2.156}
  - {center: [-14.0, 4.0, 2.5], yaw: -0.842}
robot:
  type: quadcopter
  mass: 1.5
  drag: 0.1
field:
  speed: 7.0
  gain: {type: atan, k_f: 1.0}
controller:
  type: quadcopter
  k_v: 1.0
  k_beta: 2.5
  heading: field           # the camera points along the field
initial:
  position: [-4.0, 1.0, 2.0]    # not given: at rest, 3 m before the first gate
time:
  duration: 45.0           # two laps
  control_rate: 120
  substeps: 2
convergence:
  distance: 0.5
runs:
  - label: smooth
    title: "smooth path (quintic spline, C4)"
  - label: c1
    title: "C1 concatenation of cubics (the thesis' continuity)"
    curve:
      type: waypoints
      # The gates of the AlphaPilot course are not given; these eight make a 150 m lap.
      waypoints:
        - [0.0, 0.0, 2.0]
        - [20.0, -5.0, 3.0]
        - [38.0, 5.0, 4.0]
        - [40.0, 22.0, 5.0]
        - [22.0, 30.0, 4.0]
        - [2.0, 26.0, 3.0]
        - [-14.0, 18.0, 3.5]
        - [-14.0, 4.0, 2.5]
      closed: true
      continuity: c1
checks:
  - metric: converged
    run: smooth
    equals: true
  - metric: distance_max_after_convergence
    run: smooth
    max: 1.0
    note: as quad-racing
  - metric: command_step_max
    name: c1-command-spikes
    run: c1
    min: smooth/command_step_max
    note: the body-rate command jumps at the joins of the C1 path, more than anywhere on the
      smooth one
  - metric: command_step_max
    name: smooth-commands-are-smooth
    run: smooth
    max: 0.5
    note: on the smooth path the command changes by at most 0.5 per 1/120 s step (0.13 in the
      25 s test run, 0.5 leaves room for the second lap)
  - metric: command_step_max
    name: c1-commands-jump
    run: c1
    min: 1.0
    note: on the C1 path it jumps by more than 1 in one step (2.6 in the 25 s test run)
outputs:
  figures: [path, distance_comparison, controls_comparison]
