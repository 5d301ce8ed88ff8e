name: foot_roll_toes
description: >
  The posture baseline starting rolled 3 degrees onto both toe edges (heels lifted), at rest.
extends: stand.yaml
duration: 5.0
initial_state:
  foot_roll:
    feet: both
    edge: toe
    angle_deg: 3.0
