name: nava_authors_two_feet
description: >
  Nava et al. 2016, Figs. 3, 5 as the authors ran them: iCub on both feet in Gazebo under their
  Simulink torqueBalancing, read from robotology-legacy/WBI-Toolbox-controllers:
  controllers/torqueBalancing/initTorqueBalancing.m at 54601b9 (2016-03-04, the IROS
  submission's master: CONFIG.Ts = 0.01, a 100 Hz controller), robots/icubGazeboSim/gains.m there
  (two feet: CoM gains 50 with 2 sqrt(50) damping, angular momentum gains 10 and 2 sqrt(10),
  impedances torso 10/10/20, arms 10/10/10/8, legs 30/30/30/60/10/10, dampings 0) and the
  postural form of src/balancingController.m (later in 2016: damped Lambda^+ with reg.pinvDamp 0.01,
  pinv(N M_bar, 1e-5), reg.impedances 0.1, reg.dampings 0: controller.postural authors_simulink).
  At 54601b9 that Simulink model ran the classical law with diagonal impedances and
  reg.pinvDamp 1e-6 (run with --set controller.variant=classical). The start posture is the
  two-feet one of the custom MATLAB simulator (mex-wholebodymodel 8ba926e,
  integrateForwardDynamics_SoT.m: torso -10/0/0, arms -20/30/0/45, legs 25.5/0.1/0/-18.5/-5.5/-0.1
  deg; torso order pitch, roll, yaw assumed). The reference is the paper's (5 cm, 0.3 Hz along y)
  with the MATLAB ramp 1 - exp(-t/0.25); their Gazebo demo file used 3.5 cm at 0.35 Hz.
  The plant as theirs: the controller at 100 Hz (their 10 ms), a zero-order hold between ticks
  (gazebo-yarp-plugins 5e0c1f9, ControlBoardDriver.cpp onUpdate on WorldUpdateBegin: the last
  torque reference re-sent at every physics step),
  and viscous joint damping 1 N m s/rad on every joint, the 2016 Gazebo iCub's
  (robotology-legacy/icub-gazebo-legacy b3fc742, icub/icub.sdf: <damping>1</damping>, friction
  0; icub-models' iCubGazeboV2_5 URDF has the same 1.0), which their controller did not
  compensate (no such term in the Simulink model's controllerFCN at 54601b9: its h is the
  rigid-body bias; controller.compensate_joint_damping false). With the damping, 10 s at 100 Hz
  complete for this form, for classical and for authors_matlab, at RMS |H~| ~0.2 (the damping is
  a model error the controller does not know); with --set plant.joint_damping=0 each diverges
  within 3 s (PyBullet 1.2-1.9 s, MuJoCo 1.3-2.6 s; tests/test_nava_authors_plant.py). Their dampings 0 are 0.125 here (the schema's
  postural gains are positive; 1e-9 gives the same RMS |H~| to 0.5 %).
robot: icub
duration: 60.0
dt_sim: 0.001
control_rate: 100     # their CONFIG.Ts = 0.01
stance:
  feet: both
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
    l_hip_roll: 0.1
    l_hip_yaw: 0.0
    l_knee: -18.5
    l_ankle_pitch: -5.5
    l_ankle_roll: -0.1
    r_hip_pitch: 25.5
    r_hip_roll: 0.1
    r_hip_yaw: 0.0
    r_knee: -18.5
    r_ankle_pitch: -5.5
    r_ankle_roll: -0.1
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
  postural: authors_simulink
  gains:
    kp_com: 50
    kd_com: 14.142      # 2 sqrt(50)
    kp_ang: 6.3246      # 2 sqrt(10): their DAngularMomentum
    ki_ang: 10.0        # their PAngularMomentum
    kp_postural: [10, 10, 20,  10, 10, 10, 8,  10, 10, 10, 8,
                  30, 30, 30, 60, 10, 10,  30, 30, 30, 60, 10, 10]
    # their gain.dampings = 0 * sqrt(impedances) (Gazebo's joint damping stood in); the schema
    # takes positive gains: the custom MATLAB simulator's 0.125
    kd_postural: 0.125
  compensate_joint_damping: false   # their controllers had no such term
plant:
  joint_damping: 1.0   # the 2016 Gazebo iCub's <damping>1</damping> on every joint
stop:
  max_joint_error: 3.0
log:
  rate: 100
