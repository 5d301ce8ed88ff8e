name: ramv_stand
description: >
  Kanamiya 2018 RAM/V controller (eq. 15), quiet standing on two feet for 30 s through the joint
  actuator (controller.servo: the PD servo with iCub's position gains by default, or
  rigid_engine). tests/test_ramv.py checks, with the rigid engine servo, that the CoM and
  base-orientation errors of eqs. (11)-(12) converge and both contacts hold. RAV mode:
  reaction_null_space (eq. 20); choose another with --set controller.rav=...
robot: icub
duration: 30.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
controller:
  type: ramv
  rav: reaction_null_space
  damping: 1.0e-4
log:
  rate: 200
