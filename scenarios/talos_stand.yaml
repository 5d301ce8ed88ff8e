name: talos_stand
description: >
  TALOS (models/talos.yaml): the posture baseline (gravity compensation on the contacts + joint PD
  about the home posture, the SRDF's half_sitting) standing on two feet for 30 s with no push.
robot: talos
duration: 30.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: both
controller:
  type: posture_pd
log:
  rate: 200
