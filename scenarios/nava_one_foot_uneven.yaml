name: nava_one_foot_uneven
description: >
  nava_one_foot with uneven diagonal postural gains, beyond the instability threshold that
  `balancectl analyze scenarios/nava_one_foot.yaml --sweep postural_spread=1,1.5,2,2.5,3` finds
  for the classical loop (between exponents 2 and 2.5): the public postural gains spread about
  their geometric mean with exponent 3 (max/min ratio 12.5^3 = 1953). The corrected variant uses
  the same numbers as its Kbar_p (eq. 23). Run each with --set controller.variant=classical|corrected.
extends: nava_one_foot.yaml
controller:
  type: momentum
  variant: classical
  gains:
    kp_postural: [1.8, 48.5, 14.4, 1.8, 1.8, 1.8, 0.92, 1.8, 1.8, 1.8, 0.92, 48.5, 48.5, 14.4, 14.4, 1800.0, 1800.0, 48.5, 225.0, 48.5, 388.0, 1800.0, 1800.0]
    kbar_p: [1.8, 48.5, 14.4, 1.8, 1.8, 1.8, 0.92, 1.8, 1.8, 1.8, 0.92, 48.5, 48.5, 14.4, 14.4, 1800.0, 1800.0, 48.5, 225.0, 48.5, 388.0, 1800.0, 1800.0]
