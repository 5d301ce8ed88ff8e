name: max_push_two_feet
description: >
  The momentum controller of Nava et al. 2016 on two feet, CoM reference held constant, pushed
  forward (+x, the direction the robot faces) on the torso (chest link) for 0.1 s at t = 1 s, run
  for 4 s: the scenario of `balancectl max-push`, which replaces the push by its own magnitudes.
  Switch the variant with --set controller.variant=classical|corrected, or the controller with
  --set 'controller={type: ramv, rav: reaction_null_space}'.
robot: icub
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
    force: [40.0, 0.0, 0.0]
    point: [0.0, 0.0, 0.0]
stop:
  # A push leaves the posture far from q_j^d for a while (|q_j - q_j^d| passes 3 rad at ~95 N
  # while the robot still recovers): the bound is decided by a fall (base height, a non-foot
  # contact) or a real divergence (non-finite values, torques 100x the limits), not by this.
  max_joint_error: 10.0
log:
  rate: 200
