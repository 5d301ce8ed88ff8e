name: ramv_foot_roll_at_rest
description: >
  At rest: the CoM stays behind the edge, so gravity flattens the feet without any controller
  (the falling case of the paper is the file without _at_rest).
  Kanamiya 2018, Sec. 7: iCub starts at rest rolled 4 deg onto the toe edges of both feet (heels
  lifted), the CoM recentred over the feet at the home posture before the roll. The RAM/V
  controller holds the CoM where it starts and the base at its levelled (feet-flat) orientation;
  the RAV input decides the recovery: --set controller.rav=off (no theta_dot^am),
  roll_noncollocated (eq. 21, base IMU), roll_collocated (eq. 22, foot IMU).
robot: icub
duration: 5.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
initial_state:
  recentre_com: true
  foot_roll:
    feet: both
    edge: toe
    angle_deg: 4.0
controller:
  type: ramv
  rav: roll_collocated
stop:
  max_joint_error: 3.0
log:
  rate: 200
