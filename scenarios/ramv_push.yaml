name: ramv_push
description: >
  The RAM/V controller (eq. 15) on two feet, pushed on the torso (chest link) at t = 1 s for 0.1 s,
  40 N forward (+x, the direction the robot faces). Vary the push with
  --set pushes.0.force=[0,40,0] (sideways, towards the left foot) and the RAV input with
  --set controller.rav=off|reaction_null_space|roll_noncollocated|roll_collocated.
robot: icub
duration: 4.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
controller:
  type: ramv
  rav: roll_collocated
pushes:
  - link: torso
    t_start: 1.0
    duration: 0.1
    force: [40.0, 0.0, 0.0]
    point: [0.0, 0.0, 0.0]
stop:
  max_joint_error: 3.0
log:
  rate: 200
