name: ramv_rav_modes
description: >
  Kanamiya 2018, Sec. 6: the RAM/V controller (eq. 15) on two feet, the CoM swaying along y
  (0.02 m, 0.3 Hz) while the base link yaws (10 deg, 0.5 Hz). With
  --set controller.rav=zero_angular_momentum (eq. 19) the centroidal angular momentum stays near
  zero (the upper body and arms counter-rotate); with --set controller.rav=reaction_null_space
  (eq. 20) the coupling angular momentum H_C theta_dot does instead.
robot: icub
duration: 6.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
references:
  com:
    type: sinusoid
    axis: y
    amplitude: 0.02
    frequency: 0.3
    phase: -1.5707963267948966  # starts at rest: y = A (1 - cos(2 pi f t)), no velocity step
  base_orientation:
    type: sinusoid
    axis: z
    amplitude_deg: 10.0
    frequency: 0.5
controller:
  type: ramv
  rav: zero_angular_momentum
stop:
  max_joint_error: 3.0
log:
  rate: 200
