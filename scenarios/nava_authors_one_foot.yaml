name: nava_authors_one_foot
description: >
  Nava et al. 2016, Figs. 1, 2, 4 as the authors ran them: iCub welded on its left foot in their
  custom MATLAB simulator, read from robotology-legacy/mex-wholebodymodel at 8ba926e (2016-03-08,
  "updatings for IROS"), matlab-src/torqueBalancing_matlab/StackOfTask_balancing/:
  gainsAndConstraints_SoT.m (one foot: CoM gains 40/45/40 with 2 sqrt(.) damping, angular
  integral 5 with 2 sqrt(5) damping, postural impedances /20 and dampings 0.125, the postural
  form of their "new postural task": controller.postural authors_matlab), generTraj_SoT.m (5 cm,
  0.3 Hz along y, amplitude ramp 1 - exp(-t/0.25)), integrateForwardDynamics_SoT.m (the start
  posture for the left foot, swing leg adjusted below; torso order pitch, roll, yaw assumed; their
  wrist pronosupination is not in this model) and forwardDynamics_SoT.m. The plant as theirs:
  that simulator integrates dNu = M \ (Jc' fc + [0; tau] - h) (no joint damping, no friction: the
  rigid-body model; plant.joint_damping 0) with MATLAB's variable-step ode15s (RelTol 1e-5,
  AbsTol 1e-5, output every 0.01 s over 10 s; integrateForwardDynamics_SoT.m) and evaluates the
  controller inside the ODE's right-hand side, continuously: here 1 kHz physics and control, the
  closest this runner comes (the run stops with an error within 0.01 rad of a joint limit).
  Run the classical variant (their use_Orientation = 0: diagonal impedances, no angular integral)
  with --set controller.variant=classical.
robot: icub
duration: 60.0
dt_sim: 0.001
control_rate: 1000
stance:
  feet: left
  stance_contact: welded
  swing_clearance: 0.0   # the swing sole stays where the posture below puts it
initial_state:
  posture:
    torso_pitch: -10.0
    torso_roll: 0.0
    torso_yaw: 0.0
    l_shoulder_pitch: -20.0
    l_shoulder_roll: 30.0
    l_shoulder_yaw: 0.0
    l_elbow: 45.0
    r_shoulder_pitch: -20.0
    r_shoulder_roll: 30.0
    r_shoulder_yaw: 0.0
    r_elbow: 45.0
    l_hip_pitch: 25.5
    l_hip_roll: 15.0
    l_hip_yaw: 0.0
    l_knee: -18.5
    l_ankle_pitch: -5.5
    l_ankle_roll: -0.1
    # their swing leg is [25.5, 5, 0, -40, -5.5, -0.1]: its sole would hang rolled by ~20 deg,
    # which this project's start-up IK flattens by moving every joint (r_ankle_roll -21 deg, 4 deg
    # from its limit). These are the nearest angles with hip roll 0 whose sole is flat (it hangs
    # 6.3 cm above the stance sole's plane), so the IK leaves the posture as it is.
    r_hip_pitch: 33.13
    r_hip_roll: 0.0
    r_hip_yaw: -3.56
    r_knee: -32.83
    r_ankle_pitch: -12.67
    r_ankle_roll: -15.76
references:
  com:
    type: sinusoid
    axis: y
    amplitude: 0.05
    frequency: 0.3
    ramp: 0.25
    ramp_shape: exponential
controller:
  type: momentum
  variant: corrected
  postural: authors_matlab
  gains:
    kp_com: [40, 45, 40]
    kd_com: [12.649, 13.416, 12.649]   # 2 sqrt(kp_com)
    kp_ang: 4.4721                     # 2 sqrt(5): their gainMomentum
    ki_ang: 5.0                        # their gainPhi
    # impedances / 20: torso, left arm, right arm, left (stance) leg, right leg
    kp_postural: [1.0, 1.0, 1.0,  0.75, 0.75, 0.75, 0.25,  0.75, 0.75, 0.75, 0.25,
                  3.5, 3.5, 3.25, 1.5, 0.5, 0.5,  1.0, 1.0, 1.0, 0.5, 0.5, 0.5]
    kd_postural: 0.125                 # their 0.5 * ones / 4
  compensate_joint_damping: false      # their controller had no such term (and no damping to meet)
plant:
  joint_damping: 0   # their simulator's rigid-body dynamics: no joint damping
stop:
  max_joint_error: 3.0
log:
  rate: 100
