# Rezende (2022), Section 5.3.3 and Appendix B, Figures 5.29-5.30: a 6-DOF arm follows, in
# joint space, a closed curve whose tool draws a vertical circle with the tool along the
# circle's normal; the distance is measured on the torus (B.4).
name: manipulator-circle
title: KUKA-like arm drawing a circle from joint space
thesis: "5.3.3, App. B, Fig. 5.29-5.30"
description: >
  The joint-space curve comes from inverse kinematics of a circle (radius 0.15 m, centre 0.6 m
  ahead and 0.5 m up, tool along +x) for the KR5 arc. The field acts on the joint velocities
  directly, from the stretched-out, singular pose q = 0; no inverse kinematics is needed online.
  (The thesis' robot drew its circle twice per lap of the joint curve; with this IK branch the
  joint curve closes after one turn of the circle, see vfnav.kinematics.circle.)
curve:
  type: joint_circle
  arm: kr5
  center: [0.6, 0.0, 0.5]
  radius: 0.15
  normal: [1.0, 0.0, 0.0]
  n_samples: 360
  laps: 1
robot:
  type: joint_arm
  arm: kr5
  q_dot_max: 1.5           # rad/s, chosen
field:
  speed: 0.5               # rad/s in joint space, chosen
  gain: {type: atan, k_f: 2.0}   # 1/rad, chosen
controller:
  type: joint_velocity
initial:
  position: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # all joints at 0 (singular, stretched out)
time:
  duration: 30.0
  control_rate: 100
  substeps: 1
convergence:
  distance: 0.01           # rad
  settle: 2.0            # the max after convergence is taken from 2 s after D first got there
checks:
  - metric: converged
    equals: true
  - metric: tool_error_max_after_convergence
    max: 0.005
    note: once on the joint curve, the tool stays within 5 mm of its circle
outputs:
  figures: [tool_path, distance]
