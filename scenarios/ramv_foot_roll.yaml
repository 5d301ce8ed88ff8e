name: ramv_foot_roll
description: >
  Kanamiya 2018, Sec. 7: a roll under way towards a fall. iCub rolled 4 deg onto the toe edges of
  both feet (heels lifted, the CoM recentred over the feet at the home posture before the roll)
  and still rolling forward about that edge at 20 deg/s, the whole body turning rigidly: without
  the RAV term (--set controller.rav=off) it falls. The RAM/V controller holds the CoM where it
  starts and the base at its levelled (feet-flat) orientation; the RAV input decides the recovery:
  --set controller.rav=off|roll_noncollocated (eq. 21, base IMU)|roll_collocated (eq. 22, foot
  IMU). The joint actuator is controller.servo (type pd, iCub's position gains; or rigid_engine).
  ramv_foot_roll_at_rest.yaml is the same roll at rest, which gravity flattens by itself.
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
    rate_deg_s: 20.0
controller:
  type: ramv
  rav: roll_collocated
stop:
  max_joint_error: 3.0
log:
  rate: 200
