# TALOS (PAL Robotics), talos_reduced.urdf of the example-robot-data package (Gepetto/LAAS),
# reduced to the 22 joints that balance: torso 2, arms 2x4, legs 2x6 (the wrists, grippers and
# head are locked). A second humanoid for balancectl, three times iCub's size: 90.27 kg.
# Units: angles in degrees in this file (converted on load), lengths in metres, torques in N m.
name: talos
urdf:
  distribution: example-robot-data   # pip install example-robot-data (a cmeel wheel, no Python module)
  file: cmeel.prefix/share/example-robot-data/robots/talos_data/robots/talos_reduced.urdf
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

# Feet. The sole is the bottom of the ankle-roll link's collision mesh (ankle_X_collision.stl,
# mirrored in y for the right foot): its lowest vertex is at z = -0.10740 m in the link frame
# (the URDF's own left_sole_link is 0.4 mm higher, at -0.107), under the ankle (x = y = 0), z up,
# x along the foot. The mesh's sole is a pad rounded at its edges; the support rectangle is the
# largest axis-aligned rectangle (2.5 mm grid) inside the convex hull of the mesh vertices within
# 1 mm of the lowest one (hull 0.0217 m^2, rectangle 84% of it; tests/test_talos_model.py
# re-measures it from the STL). The right foot's is the left one mirrored (y -> -y).
feet:
  left:
    link: leg_left_6_link
    sole_frame: l_sole_contact
    position: [0.0, 0.0, -0.1074]
    rpy_deg: [0.0, 0.0, 0.0]
    rectangle: {x_min: -0.0975, x_max: 0.09, y_min: -0.0425, y_max: 0.055}
  right:
    link: leg_right_6_link
    sole_frame: r_sole_contact
    position: [0.0, 0.0, -0.1074]
    rpy_deg: [0.0, 0.0, 0.0]
    rectangle: {x_min: -0.0975, x_max: 0.09, y_min: -0.055, y_max: 0.0425}

allowed_contact_links: []

defaults:
  posture_pd:
    kp: [400, 400,  50, 50, 50, 50,  50, 50, 50, 50,  500, 1000, 1000, 1000, 1000, 1000,  500, 1000, 1000, 1000, 1000, 1000]
    kd: [10, 10,  2, 2, 2, 2,  2, 2, 2, 2,  15, 30, 30, 30, 30, 30,  15, 30, 30, 30, 30, 30]
  momentum:
    kp_com: [50, 50, 10]
    kp_ang: 1
    ki_ang: 0.25
    kp_postural: [80, 80,  20, 20, 20, 20,  20, 20, 20, 20,  50, 100, 100, 100, 200, 200,  50, 100, 100, 100, 200, 200]
    kbar_p: [1, 1,  1, 1, 1, 1,  1, 1, 1, 1,  1, 1, 1, 1, 1, 1,  1, 1, 1, 1, 1, 1]
  ramv:
    k_pc: 10
    k_ob: 10
    k_rav: null
    k_of: 20
    k_sw: 10
    k_limits: 5

link_aliases:
  torso: torso_2_link
  pelvis: base_link
  base: base_link
