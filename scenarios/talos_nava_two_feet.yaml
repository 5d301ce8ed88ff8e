name: talos_nava_two_feet
description: >
  Nava et al. 2016, Sec. III-B2 and V-A (scenarios/nava_two_feet.yaml) on TALOS
  (models/talos.yaml): both feet on the ground, the contact wrenches from the QP (16)-(19) with
  friction cones; the CoM follows a sinusoid along y of 0.05 m at 0.3 Hz; q_j^d = q_j(0); the
  TALOS default gains. Run each variant with --set controller.variant=classical|corrected.
robot: talos
duration: 60.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
references:
  com:
    type: sinusoid
    axis: y
    amplitude: 0.05
    frequency: 0.3
    ramp: 3.33
controller:
  type: momentum
  variant: classical
stop:
  max_joint_error: 3.0
log:
  rate: 100
