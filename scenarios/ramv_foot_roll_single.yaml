name: ramv_foot_roll_single
description: >
  Kanamiya 2018, Sec. 7, single stance, a roll under way: iCub on its left foot (the CoM over
  it), the foot rolled 3 deg onto its toe edge and still rolling forward at 10 deg/s, the right
  foot held in the air by the swing task of eq. (14). Without the RAV term
  (--set controller.rav=off) it falls; choose the RAV input with
  --set controller.rav=off|roll_noncollocated|roll_collocated.
  ramv_foot_roll_single_at_rest.yaml is the same roll at rest.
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
    rate_deg_s: 10.0
references:
  swing_foot:
    type: constant
controller:
  type: ramv
  rav: roll_collocated
stop:
  # 6 rad (not 3): falling on one foot the swing leg and arms fly out by more than 3 rad of joint
  # norm before the base reaches stop.min_base_height, and this scenario is about the fall
  max_joint_error: 6.0
log:
  rate: 200
