# The default suite of `balancectl scorecard` (docs/scorecard.md): iCub on PyBullet (or MuJoCo,
# --engine), each trial just long enough for its metrics, sized so that the whole suite for four
# controllers runs in <= 15 min on a 2-core machine (`balancectl scorecard
# scenarios/suites/balance.yaml --controller classical ... --check` prints the run count and the
# estimate; `make bench-scorecard` measures it).
name: balance
description: >
  Stand, CoM tracking, the largest push survived forward, backward and sideways at the torso
  (max-push's bisection), a roll under way onto each edge of the feet (ensembles of 3 seeded
  runs: a fall there is a sensitive outcome) and standing on one foot.
stances:
  two_feet:
    scenario: ../stand.yaml
    description: both feet on the ground (unilateral frictional contacts)
    set:
      # a fall is decided by the base height or a non-foot contact, not by |q_j - q_j^d|, which
      # passes 3 rad in pushes the robot still recovers from (scenarios/max_push_two_feet.yaml)
      stop.max_joint_error: 10.0
      log.rate: 100
  one_foot:
    scenario: ../ramv_single_stance.yaml
    description: the left foot on the ground, the right foot held 5 cm up (swing reference constant)
    set:
      references.swing_foot: {type: constant}
      stop.max_joint_error: 6.0
      log.rate: 100
controllers:
  # Nava et al. 2016: eq. (15) with K_i of eq. (12); the integral-corrected postural task of
  # Lemma 2, eq. (23) as printed or as the authors' Simulink torqueBalancing computes it
  classical:
    controller: {type: momentum, variant: classical}
  corrected_paper:
    controller: {type: momentum, variant: corrected, postural: paper}
  corrected_simulink:
    controller: {type: momentum, variant: corrected, postural: authors_simulink}
  # Kanamiya 2018 RAM/V (eq. 15) through its scenarios' joint actuator (the PD servo with iCub's
  # position gains, on the default damped plant) and the collocated RAV input of its push and
  # roll scenarios (eq. 22)
  ramv:
    controller: {type: ramv, rav: roll_collocated}
  # the TSID baseline (plugins/balancectl-tsid); needs that plugin installed
  tsid:
    controller: {type: tsid}
trials:
  stand:
    stance: two_feet
    duration: 3.0
    description: quiet standing from the home posture
  com_tracking:
    stance: two_feet
    duration: 5.0
    description: the CoM follows 2 cm sideways at 0.5 Hz (amplitude ramped in over 1 s)
    set:
      references.com: {type: sinusoid, axis: y, amplitude: 0.02, frequency: 0.5, ramp: 1.0}
  push_forward:
    stance: two_feet
    duration: 3.0
    description: the largest 0.1 s push on the torso at t = 1 s forward (+x) survived
    max_push: {link: torso, direction: x, duration: 0.1, t_start: 1.0, low: 10, high: 160, tol: 5, verify: 2}
  push_backward:
    stance: two_feet
    duration: 3.0
    description: the same, backward (-x)
    max_push: {link: torso, direction: -x, duration: 0.1, t_start: 1.0, low: 10, high: 160, tol: 5, verify: 2}
  push_sideways:
    stance: two_feet
    duration: 3.0
    description: the same, sideways towards the left foot (+y)
    max_push: {link: torso, direction: y, duration: 0.1, t_start: 1.0, low: 10, high: 160, tol: 5, verify: 2}
  roll_toe:
    stance: two_feet
    duration: 3.0
    description: both feet rolled 3 deg onto their toe edges and still rolling at 10 deg/s
    set:
      initial_state.recentre_com: true
      initial_state.foot_roll: {feet: both, edge: toe, angle_deg: 3.0, rate_deg_s: 10.0}
    ensemble: 3
    perturbation: 1.0e-3
  roll_heel:
    stance: two_feet
    duration: 3.0
    description: both feet rolled 3 deg onto their heel edges, rolling at 10 deg/s
    set:
      initial_state.recentre_com: true
      initial_state.foot_roll: {feet: both, edge: heel, angle_deg: 3.0, rate_deg_s: 10.0}
    ensemble: 3
    perturbation: 1.0e-3
  roll_inner:
    stance: one_foot
    duration: 3.0
    description: on the left foot, rolled 3 deg onto its inner edge, rolling at 10 deg/s
    set:
      initial_state.foot_roll: {feet: left, edge: inner, angle_deg: 3.0, rate_deg_s: 10.0}
    ensemble: 3
    perturbation: 1.0e-3
  roll_outer:
    stance: one_foot
    duration: 3.0
    description: on the left foot, rolled 3 deg onto its outer edge, rolling at 10 deg/s
    set:
      initial_state.foot_roll: {feet: left, edge: outer, angle_deg: 3.0, rate_deg_s: 10.0}
    ensemble: 3
    perturbation: 1.0e-3
  one_foot:
    stance: one_foot
    duration: 4.0
    description: standing on the left foot, the right foot held up
