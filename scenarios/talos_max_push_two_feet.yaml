name: talos_max_push_two_feet
description: >
  max_push_two_feet.yaml on TALOS (models/talos.yaml): the momentum controller of Nava et al. 2016
  on two feet, CoM reference held constant, pushed forward (+x) on the torso (torso_2_link) for
  0.1 s at t = 1 s with 110 N (the impulse per kilogram of 40 N on iCub), run for 4 s; the
  scenario of `balancectl max-push`, which replaces the push by its own magnitudes. Switch the
  variant with --set controller.variant=classical|corrected.
robot: talos
duration: 4.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
controller:
  type: momentum
  variant: classical
pushes:
  - link: torso
    t_start: 1.0
    duration: 0.1
    force: [110.0, 0.0, 0.0]
    point: [0.0, 0.0, 0.0]
stop:
  max_joint_error: 10.0
log:
  rate: 200
