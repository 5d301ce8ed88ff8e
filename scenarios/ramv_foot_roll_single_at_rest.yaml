name: ramv_foot_roll_single_at_rest
description: >
  At rest: the CoM stays behind the edge, so gravity flattens the feet without any controller
  (the falling case of the paper is the file without _at_rest).
  Kanamiya 2018, Sec. 7, single stance: iCub on its left foot (the CoM over it), the foot rolled
  3 deg onto its toe edge at rest, the right foot held in the air by the swing task of eq. (14).
  Choose the RAV input with --set controller.rav=off|roll_noncollocated|roll_collocated.
robot: icub
duration: 5.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: left
  stance_contact: ground
  swing_clearance: 0.05
initial_state:
  foot_roll:
    feet: left
    edge: toe
    angle_deg: 3.0
references:
  swing_foot:
    type: constant
controller:
  type: ramv
  rav: roll_collocated
stop:
  max_joint_error: 3.0
log:
  rate: 200
