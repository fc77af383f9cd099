# Rezende (2022), Section 5.3.3 and Appendix B: the thesis' 2:1 case (the tool draws its circle
# twice per lap of the joint curve) and a joint curve that winds round the torus (B.4).
name: manipulator-winding
title: KUKA-like arm, 2:1 joint curve and a joint that winds round the torus
thesis: "5.3.3, App. B, Fig. 5.29-5.30"
description: >
  The circle of manipulator-circle (radius 0.15 m, centre 0.6 m ahead and 0.5 m up, tool along
  +x), but the tool also rolls about its axis, so the pose, and with it the joint curve,
  comes back only after the roll has made whole turns. two-to-one: half a roll turn per circle
  (laps 2, roll_turns 1): after one circle joint 6 is pi away from its start, after two it is
  back modulo 2 pi, so the tool draws its circle twice per lap of the joint curve, the thesis'
  "2 laps on the circle while completing only one lap on the curve C" (the thesis does not say
  how its curve got that property; this is one construction). winding: one roll turn per
  circle (laps 1, roll_turns 1). In both joint 6 turns once round per lap (winding number
  k_6 = -1), so the curve is open in R^6 and closed only on the torus, where the distance is
  (B.4). The field follows it from q = 0 (singular, stretched out). The simulated arm has no
  joint position limits: a KR5's joint 6 (+-350 deg) could not turn endlessly.
curve:
  type: joint_circle
  arm: kr5
  center: [0.6, 0.0, 0.5]
  radius: 0.15
  normal: [1.0, 0.0, 0.0]
  n_samples: 720
  laps: 2
  roll_turns: 1
robot:
  type: joint_arm
  arm: kr5
  q_dot_max: 1.5           # rad/s, as manipulator-circle
field:
  speed: 0.5               # rad/s in joint space, as manipulator-circle
  gain: {type: atan, k_f: 2.0}
controller:
  type: joint_velocity
initial:
  position: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
time:
  duration: 60.0
  control_rate: 100
  substeps: 1
convergence:
  distance: 0.01           # rad
  settle: 2.0
runs:
  - label: two-to-one
    title: "2:1: two circles per lap of the joint curve (laps 2, roll_turns 1)"
  - label: winding
    title: "1:1 with one roll turn per circle (laps 1, roll_turns 1)"
    curve:
      type: joint_circle
      arm: kr5
      center: [0.6, 0.0, 0.5]
      radius: 0.15
      normal: [1.0, 0.0, 0.0]
      n_samples: 360
      laps: 1
      roll_turns: 1
checks:
  - metric: converged
    equals: true
  - metric: tool_error_max_after_convergence
    max: 0.005
    note: once on the joint curve, the tool stays within 5 mm of its circle
  - metric: tool_laps_per_lap
    name: two-circles-per-lap-min
    run: two-to-one
    min: 1.98
    note: the tool draws its circle twice per lap of the joint curve (1% for the partial lap
      at the end of the run, whose tool angle and joint arc length are not exactly in step)
  - metric: tool_laps_per_lap
    name: two-circles-per-lap-max
    run: two-to-one
    max: 2.02
  - metric: tool_laps_per_lap
    name: one-circle-per-lap-min
    run: winding
    min: 0.98
    note: once per lap here
  - metric: tool_laps_per_lap
    name: one-circle-per-lap-max
    run: winding
    max: 1.02
  - metric: winding_max
    run: two-to-one
    min: 1
    note: a joint turns round per lap (the curve winds round the torus)
  - metric: winding_max
    run: winding
    min: 1
outputs:
  figures: [tool_path, distance]
