name: push_forward
description: >
  The posture baseline on two feet, pushed forward (+x, the direction the robot faces) on the torso
  (chest link) with 40 N for 0.1 s (4 N s) at t = 1 s.
extends: stand.yaml
duration: 4.0
pushes:
  - link: torso
    t_start: 1.0
    duration: 0.1
    force: [40.0, 0.0, 0.0]
    point: [0.0, 0.0, 0.0]
