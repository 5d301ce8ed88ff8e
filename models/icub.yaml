# iCub (iCubGazeboV2_5 from the icub-models package), the 23-DoF configuration of
# Nava et al. 2016 ("Stability Analysis and Design of Momentum-based Controllers for Humanoid
# Robots", Sec. III-A: "we simulate the humanoid robot iCub with 23 DoFs").
# Units: angles in degrees in this file (converted on load), lengths in metres, torques in N m.
name: icub
urdf:
  package: icub_models          # Python package that ships the URDF
  model: iCubGazeboV2_5         # icub_models.get_model_file(model)
root_link: root_link            # the floating base frame B (DESIGN.md: never PyBullet's inertial frame)

# Controlled joints, in THE joint order of balancectl (both engines and the log use it).
# Gains given per joint below follow this order.
joints:
  - torso_pitch
  - torso_roll
  - torso_yaw
  - l_shoulder_pitch
  - l_shoulder_roll
  - l_shoulder_yaw
  - l_elbow
  - r_shoulder_pitch
  - r_shoulder_roll
  - r_shoulder_yaw
  - r_elbow
  - l_hip_pitch
  - l_hip_roll
  - l_hip_yaw
  - l_knee
  - l_ankle_pitch
  - l_ankle_roll
  - r_hip_pitch
  - r_hip_roll
  - r_hip_yaw
  - r_knee
  - r_ankle_pitch
  - r_ankle_roll

# Limbs, for the per-limb plots (joint error, torques): every controlled joint at most once.
limbs:
  torso: [torso_pitch, torso_roll, torso_yaw]
  left arm: [l_shoulder_pitch, l_shoulder_roll, l_shoulder_yaw, l_elbow]
  right arm: [r_shoulder_pitch, r_shoulder_roll, r_shoulder_yaw, r_elbow]
  left leg: [l_hip_pitch, l_hip_roll, l_hip_yaw, l_knee, l_ankle_pitch, l_ankle_roll]
  right leg: [r_hip_pitch, r_hip_roll, r_hip_yaw, r_knee, r_ankle_pitch, r_ankle_roll]

# Every other movable joint is made fixed in the prepared URDF, at this angle [deg] (default 0).
locked_joints: {}

# Known-good home posture [deg] with both soles flat on the ground (the base pose is computed
# from the feet at load time).
home_posture:
  torso_pitch: 0.0
  torso_roll: 0.0
  torso_yaw: 0.0
  l_shoulder_pitch: -35.97
  l_shoulder_roll: 29.97
  l_shoulder_yaw: 0.06
  l_elbow: 50.0
  r_shoulder_pitch: -35.97
  r_shoulder_roll: 29.97
  r_shoulder_yaw: 0.06
  r_elbow: 50.0
  l_hip_pitch: 10.0
  l_hip_roll: 0.0
  l_hip_yaw: 0.0
  l_knee: -20.0
  l_ankle_pitch: -10.0
  l_ankle_roll: 0.0
  r_hip_pitch: 10.0
  r_hip_roll: 0.0
  r_hip_yaw: 0.0
  r_knee: -20.0
  r_ankle_pitch: -10.0
  r_ankle_roll: 0.0

# Joint torque limits [N m]. Legs: the URDF's effort limits. Torso and arms: the URDF says
# 50000 (no limit); we use 60 N m, the saturation of the public iCub torque-balancing code.
torque_limits:
  torso_pitch: 60.0
  torso_roll: 60.0
  torso_yaw: 60.0
  l_shoulder_pitch: 60.0
  l_shoulder_roll: 60.0
  l_shoulder_yaw: 60.0
  l_elbow: 60.0
  r_shoulder_pitch: 60.0
  r_shoulder_roll: 60.0
  r_shoulder_yaw: 60.0
  r_elbow: 60.0
  l_hip_pitch: 55.5
  l_hip_roll: 37.0
  l_hip_yaw: 37.0
  l_knee: 37.0
  l_ankle_pitch: 37.0
  l_ankle_roll: 37.0
  r_hip_pitch: 55.5
  r_hip_roll: 37.0
  r_hip_yaw: 37.0
  r_knee: 37.0
  r_ankle_pitch: 37.0
  r_ankle_roll: 37.0

# Feet. The sole frame is at the centre of the bottom face of the foot's collision box
# (iCubGazeboV2_5: box 0.16 x 0.072 x 0.001 m at xyz (0.03, +-0.005, 0.014) in the foot link frame,
# whose z axis points down), with z up and x along the foot. The support rectangle is given in the
# sole frame: x in [x_min, x_max], y in [y_min, y_max] [m].
feet:
  left:
    link: l_foot
    sole_frame: l_sole_contact
    position: [0.03, -0.005, 0.0145]
    rpy_deg: [180.0, 0.0, 0.0]
    rectangle: {x_min: -0.08, x_max: 0.08, y_min: -0.036, y_max: 0.036}
  right:
    link: r_foot
    sole_frame: r_sole_contact
    position: [0.03, 0.005, 0.0145]
    rpy_deg: [180.0, 0.0, 0.0]
    rectangle: {x_min: -0.08, x_max: 0.08, y_min: -0.036, y_max: 0.036}

# Links that may touch the ground without counting as a fall (besides the feet).
allowed_contact_links: []

# Default gains of each controller for this robot (a scenario may override any of them).
defaults:
  posture_pd:
    # Joint PD about the home posture, with gravity compensation [N m/rad], [N m s/rad].
    kp: [60, 60, 60,  20, 20, 20, 20,  20, 20, 20, 20,  200, 200, 100, 200, 200, 200,  200, 200, 100, 200, 200, 200]
    kd: [3, 3, 3,  1, 1, 1, 1,  1, 1, 1, 1,  6, 6, 3, 6, 6, 6,  6, 6, 3, 6, 6, 6]
  momentum:
    # Nava et al. 2016 momentum-based control (balancectl/controllers/momentum.py), with the
    # known-good iCub values of the public robotology torque-balancing code.
    # CoM: kp_com is the CoM *position* gain (K_i^L of eq. 11 acting on m (x_com - x_com^d))
    # [1/s^2]; kd_com (the velocity gain K_p^L) is left out: 2 sqrt(kp_com), critical damping.
    kp_com: [50, 50, 10]
    kp_ang: 1                 # [1/s]   angular momentum gain K_p^w
    ki_ang: 0.25              # [1/s^2] angular integral gain K_i^w (corrected only; eq. 12 zeroes it for classical)
    # Classical postural stiffness K_p^j of eq. (15c) [N m/rad]: torso, left arm, right arm,
    # left leg, right leg. kd_postural is left out: 2 sqrt(kp_postural * diag M_bar_j(q_j^d)),
    # critical damping of each joint alone. (2 sqrt(kp) in N m s/rad, the public MATLAB code's rule,
    # puts a closed-loop pole near -2700 1/s on the light joints: at 1 kHz the torques were measured
    # to chatter at their limits.)
    kp_postural: [10, 30, 20,  10, 10, 10, 8,  10, 10, 10, 8,  30, 30, 20, 20, 100, 100,  30, 50, 30, 60, 100, 100]
    # Corrected postural gains Kbar_p of eq. (23) [1/s^2]: K_p^j = Kbar_p N_Lambda M_bar_j.
    # With Kbar_p = kp_postural the corrected loop is ~20x softer than the classical one (median
    # postural closed-loop omega^2 on the left foot at home: 12 vs 270 1/s^2). So Kbar_p is
    # kp_postural / diag M_bar_j(q_home) (2 significant digits): each joint gets the classical
    # stiffness on the diagonal of K_p^j and closed-loop postural frequencies of the same range.
    # kbar_d is left out: 2 sqrt(kbar_p), critical damping.
    kbar_p: [37, 110, 190,  88, 94, 220, 180,  88, 94, 220, 180,  100, 96, 1100, 290, 7400, 8600,  100, 160, 1600, 870, 7400, 8600]
  ramv:
    # Kanamiya 2018 RAM/V controller (balancectl/controllers/ramv.py): velocity-resolved, so every
    # gain is a rate [1/s], the inverse of the time constant of its error (the joint servo tracks
    # the joint rates within ~2 ms, far faster than any of these).
    k_pc: 10                  # K_pC of eq. (11): CoM errors decay with a 0.1 s time constant
    k_ob: 10                  # K_oB of eq. (12): base-orientation errors, also 0.1 s
    # Separate RAV gain of eq. (21). null: Delta omega^ref = -K_oB e_oB exactly as written; a
    # scenario may set one (the feasibility study found eq. (21) recovers a foot roll only with a
    # RAV gain above K_oB).
    k_rav: null
    # K_oF of eq. (22). With stiff joints a sole rolling on its edge turns at
    # omega_pend + (a.I_C a / I_e)(K_oF - K_oB) e_oF (omega_pend: the locked-body pendulum, I_e the
    # locked inertia about the edge; balancectl/analysis/edge_roll.py), so the RAV input recovers
    # actively only for K_oF > K_oB; on iCub a.I_C a / I_e = 0.19 (both toe edges), so 2 K_oB gives
    # an active recovery rate of 1.9 1/s, not K_oB.
    k_of: 20
    k_sw: 10                  # K_SW of eq. (14): swing-foot twist errors, 0.1 s
    k_limits: 5               # joint-limit gradient projection: 5 1/s out of the outer 10% of a range
  servo:
    # The torque-level PD joint servo of balancectl/sim/actuator.py (controller.servo.type: pd):
    # iCub's position-control gains in the authors' simulator, the 2016 Gazebo iCub
    # (robotology-legacy/icub-gazebo-legacy b3fc742, the plant of Nava et al. 2016, and
    # robotology/icub-models up to e443fa2, 2023-02), [POSITION_CONTROL] in metric units (per
    # degree, x 180/pi here): legs kp 17.453 N m/deg = 1000 N m/rad, torso and arms 1.745 N m/deg
    # = 100 N m/rad, kd 0.174 N m s/deg = 10 N m s/rad everywhere. The legs and arms equal what
    # icub-models 3.2.0 installs (637553d) joint by joint (tests/test_servo_gains.py maps each
    # file's jointNames by name); its torso file (order yaw, roll, pitch) was stiffened in 2023 to
    # kp 1.745 / 20 / 20, kd 1.0 / 0.174 / 0.174 per degree, i.e. torso_pitch and torso_roll
    # 1146 N m/rad and 9.97 N m s/rad, torso_yaw 100 and 57.3: run those with
    # --set controller.servo.stiffness=[1146,1146,100,...] and servo.damping=[9.97,9.97,57.3,...].
    # The 2016 values are the default because they are the plant of the papers' time (measured
    # with the 2023 torso, RAM/V's eq. (19) RMS |l_C| rises from 0.0375 to 0.71: README).
    # Order: torso (3: pitch, roll, yaw), left arm (4), right arm (4), left leg (6), right leg (6).
    stiffness: [100, 100, 100,  100, 100, 100, 100,  100, 100, 100, 100,  1000, 1000, 1000, 1000, 1000, 1000,  1000, 1000, 1000, 1000, 1000, 1000]
    damping: 10

# Short names a scenario may use for links (pushes.*.link).
link_aliases:
  torso: chest
  pelvis: root_link
  base: root_link
