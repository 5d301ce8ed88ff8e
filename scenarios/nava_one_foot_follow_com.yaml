name: nava_one_foot_follow_com
description: >
  Not in the paper: nava_one_foot (Nava et al. 2016, Figs. 1, 2, 4) with the postural reference
  moved with the CoM reference, q_j^d(t) = q_j(0) + Q (x_com^d(t) - x_com^d(0)), Q the least-inertia
  joint motion that moves the CoM at zero angular momentum with the foot fixed. With q_j^d held at
  q_j(0), as in the paper, the corrected controller's equilibrium for a displaced CoM lies far from
  q_j^d (README, Nava); this run tests that explanation. Compare with nava_one_foot:
  balancectl compare scenarios/nava_one_foot.yaml --vary controller.posture_reference=fixed,follow_com
  --set controller.variant=corrected
extends: nava_one_foot.yaml
controller:
  type: momentum
  variant: classical
  posture_reference: follow_com
