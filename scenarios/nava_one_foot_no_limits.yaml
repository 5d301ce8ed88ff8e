name: nava_one_foot_no_limits
description: >
  Not in the paper: nava_one_foot (Nava et al. 2016, Figs. 1, 2, 4) with PyBullet's joint limits
  off. The corrected controller's equilibrium for a displaced CoM lies beyond the URDF limits
  (README, Nava; balancectl analyze prints how far per cm); this run tests whether the limits are
  what keeps it from settling. Compare with nava_one_foot:
  balancectl compare scenarios/nava_one_foot.yaml --vary plant.joint_limits=true,false
  --set controller.variant=corrected
extends: nava_one_foot.yaml
plant:
  joint_limits: false
