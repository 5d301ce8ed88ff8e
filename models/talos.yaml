# TALOS (PAL Robotics), talos_reduced_box.urdf of the example-robot-data package (Gepetto/LAAS):
# talos_reduced.urdf with each foot's collision mesh replaced by the sole box, the same links,
# joints and inertias (90.2722 kg). Reduced to the 22 joints that balance: torso 2, arms 2x4, legs 2x6 (the wrists, grippers and
# head are locked). A second humanoid for balancectl, three times iCub's size: 90.27 kg.
# Units: angles in degrees in this file (converted on load), lengths in metres, torques in N m.
name: talos
urdf:
  distribution: example-robot-data   # pip install example-robot-data (a cmeel wheel, no Python module)
  file: cmeel.prefix/share/example-robot-data/robots/talos_data/robots/talos_reduced_box.urdf
root_link: base_link                 # the pelvis, the root of talos_reduced's kinematic tree

# Controlled joints, in THE joint order of balancectl (both engines and the log use it).
joints:
  - torso_1_joint        # yaw
  - torso_2_joint        # pitch
  - arm_left_1_joint
  - arm_left_2_joint
  - arm_left_3_joint
  - arm_left_4_joint     # elbow
  - arm_right_1_joint
  - arm_right_2_joint
  - arm_right_3_joint
  - arm_right_4_joint
  - leg_left_1_joint     # hip yaw
  - leg_left_2_joint     # hip roll
  - leg_left_3_joint     # hip pitch
  - leg_left_4_joint     # knee
  - leg_left_5_joint     # ankle pitch
  - leg_left_6_joint     # ankle roll
  - leg_right_1_joint
  - leg_right_2_joint
  - leg_right_3_joint
  - leg_right_4_joint
  - leg_right_5_joint
  - leg_right_6_joint

# Limbs, for the per-limb plots (joint error, torques): every controlled joint at most once.
limbs:
  torso: [torso_1_joint, torso_2_joint]
  left arm: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint]
  right arm: [arm_right_1_joint, arm_right_2_joint, arm_right_3_joint, arm_right_4_joint]
  left leg: [leg_left_1_joint, leg_left_2_joint, leg_left_3_joint, leg_left_4_joint, leg_left_5_joint, leg_left_6_joint]
  right leg: [leg_right_1_joint, leg_right_2_joint, leg_right_3_joint, leg_right_4_joint, leg_right_5_joint, leg_right_6_joint]

# Every other movable joint is made fixed, at these angles [deg] (default 0): the wrists at the
# SRDF's half_sitting (arm_*_7 = 0.1 rad), the grippers and the head at 0.
locked_joints:
  arm_left_7_joint: 5.730
  arm_right_7_joint: 5.730

# Home posture [deg]: the "half_sitting" group state of example-robot-data's talos.srdf (knees
# bent 49.24 deg, the standing posture of the Gepetto/PAL examples), rounded to 0.001 deg, with
# the ankle rolls at 0 instead of -0.098 deg (which tilts the soles 0.2 deg against each other). Both
# soles are flat and parallel at it (the base pose is computed from the feet at load time).
home_posture:
  torso_1_joint: 0.0
  torso_2_joint: 0.387
  arm_left_1_joint: 14.809
  arm_left_2_joint: 9.915
  arm_left_3_joint: -0.011
  arm_left_4_joint: -30.101
  arm_right_1_joint: -14.809
  arm_right_2_joint: -9.915
  arm_right_3_joint: 0.011
  arm_right_4_joint: -30.101
  leg_left_1_joint: 0.0
  leg_left_2_joint: 0.0
  leg_left_3_joint: -23.569
  leg_left_4_joint: 49.24
  leg_left_5_joint: -25.671
  leg_left_6_joint: 0.0
  leg_right_1_joint: 0.0
  leg_right_2_joint: 0.0
  leg_right_3_joint: -23.569
  leg_right_4_joint: 49.24
  leg_right_5_joint: -25.671
  leg_right_6_joint: 0.0

# Joint torque limits [N m]: the URDF's <limit effort>.
torque_limits:
  torso_1_joint: 78.0
  torso_2_joint: 78.0
  arm_left_1_joint: 44.64
  arm_left_2_joint: 22.32
  arm_left_3_joint: 17.86
  arm_left_4_joint: 17.86
  arm_right_1_joint: 44.64
  arm_right_2_joint: 22.32
  arm_right_3_joint: 17.86
  arm_right_4_joint: 17.86
  leg_left_1_joint: 100.0
  leg_left_2_joint: 160.0
  leg_left_3_joint: 160.0
  leg_left_4_joint: 300.0
  leg_left_5_joint: 160.0
  leg_left_6_joint: 100.0
  leg_right_1_joint: 100.0
  leg_right_2_joint: 160.0
  leg_right_3_joint: 160.0
  leg_right_4_joint: 300.0
  leg_right_5_joint: 160.0
  leg_right_6_joint: 100.0

# Feet. Each ankle-roll link's collision is a box 0.21 x 0.13 x 0.02 m centred at (0, 0, -0.1)
# in the link frame (z up, x along the foot): the sole frame is the centre of its bottom face,
# z = -0.1 - 0.01 = -0.11 m (the URDF's own left_sole_link is 3 mm higher, at -0.107), with the
# link's axes; the support rectangle is that face, x in [-0.105, 0.105], y in [-0.065, 0.065] m
# (tests/test_talos_model.py re-reads it from the prepared URDF). (talos_reduced.urdf's foot
# mesh, ankle_X_collision.stl, has a pad rounded by up to 7 mm at its edges: on it PyBullet's
# feet rocked by 0.3 deg as soon as the CoP left the middle, 2-4 deg in the two-feet momentum
# scenario.)
feet:
  left:
    link: leg_left_6_link
    sole_frame: l_sole_contact
    position: [0.0, 0.0, -0.11]
    rpy_deg: [0.0, 0.0, 0.0]
    rectangle: {x_min: -0.105, x_max: 0.105, y_min: -0.065, y_max: 0.065}
  right:
    link: leg_right_6_link
    sole_frame: r_sole_contact
    position: [0.0, 0.0, -0.11]
    rpy_deg: [0.0, 0.0, 0.0]
    rectangle: {x_min: -0.105, x_max: 0.105, y_min: -0.065, y_max: 0.065}

allowed_contact_links: []

# Default gains of each controller for this robot (a scenario may override any of them).
# Transferred from iCub's (models/icub.yaml) by closed-loop frequency, not by value: TALOS is 2.7x
# heavier and about 1.9x taller, so equal N m/rad would make it ~10x softer.
defaults:
  posture_pd:
    # Joint PD about the home posture, with gravity compensation [N m/rad], [N m s/rad]: iCub's
    # legs 200/6 became 1000/30 (hip yaw 500/15), the torso 60/3 -> 400/10, the arms 20/1 -> 50/2.
    kp: [400, 400,  50, 50, 50, 50,  50, 50, 50, 50,  500, 1000, 1000, 1000, 1000, 1000,  500, 1000, 1000, 1000, 1000, 1000]
    kd: [10, 10,  2, 2, 2, 2,  2, 2, 2, 2,  15, 30, 30, 30, 30, 30,  15, 30, 30, 30, 30, 30]
  momentum:
    # Nava et al. 2016 (balancectl/controllers/momentum.py). kp_com [1/s^2] acts on
    # m (x_com - x_com^d), so iCub's values carry over as they are (kd_com left out: critical);
    # kp_ang [1/s] and ki_ang [1/s^2] likewise.
    kp_com: [50, 50, 10]
    kp_ang: 1
    ki_ang: 0.25
    # Corrected postural gains Kbar_p of eq. (23) [1/s^2] (kbar_d left out: 2 sqrt(kbar_p)):
    # iCub's, joint type by joint type (torso yaw 190, pitch 37; shoulder 88, 94, 220; elbow 180;
    # hip yaw 1100, hip roll 96, hip pitch 100, knee 290, ankle pitch 7400, ankle roll 8600), the
    # same for both legs (TALOS is symmetric; iCub's right-leg values follow its asymmetric kp).
    kbar_p: [190, 37,  88, 94, 220, 180,  88, 94, 220, 180,  1100, 96, 100, 290, 7400, 8600,  1100, 96, 100, 290, 7400, 8600]
    # Classical postural stiffness K_p^j of eq. (15c) [N m/rad] (kd_postural left out: critical per
    # joint): kbar_p x diag M_bar_j(q_home) of TALOS (2 significant digits), so that both
    # variants have iCub's closed-loop postural frequencies on the diagonal.
    kp_postural: [130, 50,  23, 110, 18, 49,  23, 110, 18, 49,  170, 150, 140, 100, 190, 80,  170, 150, 140, 100, 190, 80]
  ramv:
    # Kanamiya 2018 RAM/V: rates [1/s] (inverse time constants), robot-size independent; iCub's.
    k_pc: 10
    k_ob: 10
    k_rav: null
    k_of: 20
    k_sw: 10
    k_limits: 5

# Short names a scenario may use for links (pushes.*.link).
link_aliases:
  torso: torso_2_link
  pelvis: base_link
  base: base_link
