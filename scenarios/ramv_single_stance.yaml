name: ramv_single_stance
description: >
  Kanamiya 2018, Sec. 4-5: the RAM/V controller (eq. 15) on the left foot (ground contact, the CoM
  over it), the right (swing) foot raised by a further 0.05 m over 2 s by the swing-leg task of
  eq. (14) (orientation held), the CoM held. Through an ideal position servo
  (--set controller.servo.type=rigid_engine) the swing-foot and CoM errors converge and the stance
  foot stays flat (tests/test_ramv.py); through the default PD joint servo (iCub's position gains,
  models/icub.yaml defaults.servo) the run diverges before 3 s, with or without gravity
  feed-forward (tests/test_ramv.py, the scorecard's one_foot row).
robot: icub
duration: 5.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: left
  stance_contact: ground
  swing_clearance: 0.05
references:
  swing_foot:
    type: lift
    height: 0.05
    duration: 2.0
controller:
  type: ramv
  rav: reaction_null_space
stop:
  max_joint_error: 3.0
log:
  rate: 200
