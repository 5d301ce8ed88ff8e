name: talos_push_forward
description: >
  TALOS (models/talos.yaml): the posture baseline on two feet, pushed forward (+x, the direction
  the robot faces) on the torso (torso_2_link) with 110 N for 0.1 s (11 N s) at t = 1 s: the
  impulse per kilogram of push_forward.yaml on iCub (4 N s / 33.06 kg = 0.121 m/s, here
  11 N s / 90.27 kg = 0.122 m/s).
extends: talos_stand.yaml
duration: 4.0
pushes:
  - link: torso
    t_start: 1.0
    duration: 0.1
    force: [110.0, 0.0, 0.0]
    point: [0.0, 0.0, 0.0]
